"""A map's axis: a scenario key, or a delay, over a list of values or a range.

Written ``KEY=V1,V2,…`` or ``KEY=START:STOP:COUNT[:log]`` (``COUNT`` values from
``START`` to ``STOP`` inclusive, evenly spaced, or evenly in the logarithm).  ``KEY``
is a scenario key (``environment.K``, ``operator.B_h``, ``timing.dt_s``, …) or one
of the delays: ``round_trip_s`` (constant delays, split evenly between the two
directions), ``tf_s`` or ``tb_s`` (one direction's constant delay).  A delay axis
replaces a profile's delays by constant ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..scenario import Scenario, ScenarioError

ROUND_TRIP, FORWARD, BACKWARD = "round_trip_s", "tf_s", "tb_s"
#: the axes that set the delays themselves (constant ones)
DELAY_KEYS = (ROUND_TRIP, FORWARD, BACKWARD)


@dataclass(frozen=True)
class Axis:
    """One axis of a map: the key it sweeps and its values, in order."""

    key: str
    values: tuple[float, ...]
    log: bool = False

    @property
    def sets_delays(self) -> bool:
        return self.key in DELAY_KEYS

    def overrides(self, value: float) -> dict[str, Any]:
        """The scenario overrides of one value of this axis."""
        if self.key == ROUND_TRIP:
            return {"delay.tf_s": value / 2, "delay.tb_s": value / 2}
        if self.key in (FORWARD, BACKWARD):
            return {f"delay.{self.key}": value}
        return {self.key: value}


def parse_axis(text: str, *, base: Scenario | None = None) -> Axis:
    """``KEY=V1,V2,…`` or ``KEY=START:STOP:COUNT[:log]`` → an :class:`Axis`; a bad one is named."""
    key, sep, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not key or not spec:
        raise ScenarioError(f"axis {text!r}: expected KEY=V1,V2,… or KEY=START:STOP:COUNT[:log] "
                            "(e.g. environment.K=1:200:50:log)")
    log = False
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) == 4 and parts[3] == "log":
            log, parts = True, parts[:3]
        if len(parts) != 3:
            raise ScenarioError(f"axis {text!r}: a range is START:STOP:COUNT or START:STOP:COUNT:log")
        start, stop, count = _number(text, parts[0]), _number(text, parts[1]), _count(text, parts[2])
        if log and (start <= 0 or stop <= 0):
            raise ScenarioError(f"axis {text!r}: a log range needs START and STOP above 0")
        values = _spaced(start, stop, count, log)
    else:
        values = tuple(_number(text, v) for v in spec.split(",") if v.strip())
        if len(values) < 2:
            raise ScenarioError(f"axis {text!r}: give at least two values")
    if key in DELAY_KEYS:
        if min(values) < 0:
            raise ScenarioError(f"axis {text!r}: a delay cannot be negative")
    else:
        (base or Scenario()).with_overrides({key: values[0]})      # names the key if it is unknown
    return Axis(key, values, log)


def _spaced(start: float, stop: float, count: int, log: bool) -> tuple[float, ...]:
    if log:
        a, b = math.log(start), math.log(stop)
        inner = [math.exp(a + (b - a) * i / (count - 1)) for i in range(1, count - 1)]
    else:
        inner = [start + (stop - start) * i / (count - 1) for i in range(1, count - 1)]
    return (start, *inner, stop)                         # the ends exactly as written


def _number(text: str, value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise ScenarioError(f"axis {text!r}: {value.strip()!r} is not a number") from None
    if not math.isfinite(x):
        raise ScenarioError(f"axis {text!r}: {value.strip()!r} is not finite")
    return x


def _count(text: str, value: str) -> int:
    try:
        n = int(value)
    except ValueError:
        raise ScenarioError(f"axis {text!r}: COUNT {value.strip()!r} is not a whole number") from None
    if n < 2:
        raise ScenarioError(f"axis {text!r}: COUNT must be at least 2")
    return n
