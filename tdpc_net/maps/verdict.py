"""A map cell's stability verdict: stopped once it is unstable, judged on a longer run at the boundary.

The run's ``stable`` (docs/metrics.md) is bounded — ``max |v| ≤ factor · amplitude +
floor``, every signal finite — and not growing — the level (p99 of |v|) of the last
quarter at most ``stable_growth_max`` times that of the second.  A map is judged
cell by cell by that rule, with two changes of *when* it looks, never of *what*:

* **Early verdict.**  Every :data:`CHECK_S` of simulated time the cell looks at its
  velocities so far.  A velocity that is not finite, or above the bound of the
  whole run (``factor · excitation.peak_mps + floor``: an upper bound of the run's
  own, whatever the command), makes the whole run unstable, whatever follows — the
  cell stops there, its metrics those of the run so far (``stopped_s``).
* **A longer window at the boundary.**  The growth test compares two quarters a
  half-run apart, so a 20 s run compares 5–10 s with 15–20 s: a passivity
  controller that catches a growing oscillation at 18 s (paper, K = 20.25) reads
  as unstable, and a cell bounded over 120 s flips between its neighbours.  A cell
  whose growth over its own duration ``T`` exceeds ``stable_growth_max ** (T / W)``
  — what a steady exponential growth that fails the test over ``W`` shows over
  ``T`` — and which is not already unstable by the bound, is run on, the same run,
  to the window ``W`` (``--verdict-window``, 120 s by default), and judged there.
  Its other metrics stay those of its own duration; ``verdict_s`` says how long
  the run its ``stable`` was judged on was.

So a cell's ``stable`` is the ``W``-long run's wherever the short run could be
wrong by a steady growth, and the short run's where it is certain (unbounded) or
where only a growth faster than exponential could still turn it.  docs/maps.md
states the disagreement measured against full ``W``-long runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import metrics
from ..master import MASTER_FIELDS
from ..profiles import Profile
from ..scenario import Scenario, ceil_ticks
from ..simulator import Simulation
from ..slave import SLAVE_FIELDS

#: how often, in simulated time, a running cell looks whether it is already unstable
CHECK_S = 1.0
#: the default window a boundary cell is judged on
WINDOW_S = 120.0

_V_M, _V_S = MASTER_FIELDS.index("v_m_mps"), SLAVE_FIELDS.index("v_s_mps")


@dataclass(frozen=True)
class VerdictWindow:
    """How long a boundary cell is run for its verdict; ``window_s`` ≤ the cell's duration turns it off."""

    window_s: float = WINDOW_S

    def __post_init__(self) -> None:
        if not (math.isfinite(self.window_s) and self.window_s >= 0):
            raise ValueError(f"verdict window {self.window_s!r} s: must be a finite time ≥ 0")

    def undecided_growth(self, duration_s: float, growth_max: float) -> float:
        """The growth over ``duration_s`` above which the cell is judged on the window."""
        return growth_max ** (duration_s / self.window_s) if self.window_s > duration_s else math.inf


class _Watch:
    """Looks at a running cell's new velocities: is the whole run already unstable?"""

    def __init__(self, sim: Simulation):
        sc = sim.scenario
        self.sim = sim
        self.bound = sc.metrics.stable_v_factor * sc.excitation.peak_mps + sc.metrics.stable_v_floor_mps
        self.seen = 0

    def unstable(self) -> bool:
        sim, a = self.sim, self.seen
        v = np.array([r[_V_M] for r in sim.master_rows[a:]] + [r[_V_S] for r in sim.slave_rows[a:]])
        self.seen = sim.tick
        return not bool(np.all(np.abs(v) <= self.bound))       # a NaN is not ≤: unstable too


def _run(sim: Simulation, watch: _Watch, until: int) -> bool:
    """Advance to tick ``until`` a check at a time; True if it stopped early, unstable."""
    step = max(1, ceil_ticks(CHECK_S, sim.scenario.dt_ns))
    while sim.tick < until:
        sim.advance(min(sim.tick + step, until))
        if watch.unstable():
            return True
    return False


def judged(scenario: Scenario, *, profile: Profile | None, window: VerdictWindow) -> dict[str, Any]:
    """The cell's metrics (:func:`tdpc_net.metrics.compute`), its ``stable`` judged as the module says.

    Adds ``stopped_s`` (the simulated time it stopped at, unstable; None when it ran
    its duration), ``verdict_s`` (the run length ``stable`` was judged on) and
    ``verdict_growth`` (that run's growth ratio).
    """
    n = scenario.n_ticks
    long = scenario
    if window.window_s > scenario.timing.duration_s:
        long = scenario.with_overrides({"timing.duration_s": window.window_s})
    sim = Simulation(long, profile=profile)
    watch = _Watch(sim)
    if _run(sim, watch, n):                  # unstable before its end: stop here
        m = metrics.compute(sim.result())
        t = sim.tick * scenario.timing.dt_s
        return {**m, "stopped_s": t, "verdict_s": t, "verdict_growth": m["v_growth_last_vs_second_quarter"]}
    m = metrics.compute(sim.result())
    growth = m["v_growth_last_vs_second_quarter"]
    out = {**m, "stopped_s": None, "verdict_s": sim.tick * scenario.timing.dt_s, "verdict_growth": growth}
    bounded = m["peak_v_m_mps"] <= m["stable_v_bound_mps"] and m["peak_v_s_mps"] <= m["stable_v_bound_mps"]
    if not (bounded and growth > window.undecided_growth(scenario.timing.duration_s,
                                                           scenario.metrics.stable_growth_max)):
        return out
    if _run(sim, watch, long.n_ticks):      # unstable on the longer run
        return {**out, "stable": False, "verdict_s": sim.tick * scenario.timing.dt_s,
                "verdict_growth": math.nan}
    w = metrics.compute(sim.result())
    return {**out, "stable": w["stable"], "verdict_s": w["duration_s"],
            "verdict_growth": w["v_growth_last_vs_second_quarter"]}
