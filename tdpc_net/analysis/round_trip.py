"""The master's round-trip estimate against the delays the relay really applied (docs/design.md §1.2).

The master never configures the prediction horizon: at tick n it predicts over
``k(n) = n − j``, j the newest slot the slave has echoed (the paper's
"provided a good estimate of the current value of time-delay is given").  The
packets behind that estimate are forward packet j (stamped at master tick j)
and backward packet j (stamped at slave tick j + D).  The slave holds packet j
until its slot, so the round trip the master can see is::

    expected(n) = D·ΔT + d_bwd(j)        (d_bwd: the relay's applied backward delay)

and ``k(n)·ΔT − expected(n)`` is the estimate's lag: between 0 and one tick
(the master reads its inbox at its next tick) while nothing is lost, more
after a lost backward packet (the newest slot is then older).  The relay's
applied forward delay of packet j is listed beside it (``applied_s``): with
the playout buffer it only matters if it exceeds D·ΔT, and the packet is then
late.

:class:`RoundTrip` joins the two as they stream in.  The relay records the
messages it delivered in delivery order, stamped with the sender's tick (the
``time`` timeline, ``stamp − t0``): a master tick is resolved once the relay has
delivered messages stamped :data:`SLACK_S` plus twice the longest delay it has
applied past the packets behind it (a copy delivered later than that counts as
lost); of a duplicated packet, the least delayed copy — the first delivered —
counts.  Nothing here reads a clock.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..histogram import SignedLogHistogram
from .rows import Columns, Fifo, n_rows

#: the columns of ``/run/network/round_trip`` (on the master's tick)
FIELDS = ("estimate_s", "expected_s", "applied_s")
#: how far past a packet's stamp, beyond twice the longest applied delay, the relay must have delivered
SLACK_S = 1.0
#: the lag that counts as "within one tick" [ticks], a rounding's worth each side of [0, 1]
WITHIN = (-0.05, 1.05)


class RoundTrip:
    """The master's horizon against the relay's applied delays, tick by tick as they come.

    Parameters
    ----------
    dt_ns : ΔT.
    playout_ticks : D.
    """

    def __init__(self, dt_ns: int, playout_ticks: int):
        self.dt_ns, self.dt_s, self.D = dt_ns, dt_ns * 1e-9, int(playout_ticks)
        self.delay: dict[str, dict[int, float]] = {"fwd": {}, "bwd": {}}   #: sender tick → applied delay [s]
        self.seen = {"fwd": -1, "bwd": -1}           #: the newest sender tick delivered
        self.max_delay_s = 0.0
        self.waiting = Fifo()                        #: master ticks whose packets' delays may still come
        self.lag = SignedLogHistogram(1e-6, 1e9)
        self.within = 0

    def delivered(self, direction: str, time_ns: np.ndarray, applied_s: np.ndarray) -> None:
        """The relay delivered messages stamped ``time_ns`` after ``applied_s``."""
        table = self.delay[direction]
        ticks = np.asarray(time_ns, dtype=np.int64) // self.dt_ns
        for t, d in zip(ticks.tolist(), np.asarray(applied_s).tolist()):
            if t not in table or d < table[t]:
                table[t] = d
        if ticks.size:
            self.seen[direction] = max(self.seen[direction], int(ticks.max()))
            self.max_delay_s = max(self.max_delay_s, float(np.max(applied_s)))

    def master(self, n: np.ndarray, horizon: np.ndarray, safe: np.ndarray) -> None:
        """Master ticks: j = n − k is the newest echoed slot (none in the safe state or before the first)."""
        j = n - horizon
        keep = (j >= 0) & ~safe
        self.waiting.extend({"n": n[keep], "j": j[keep]})

    def resolve(self, *, final: bool = False) -> Columns:
        """The master ticks whose packets' delays have come (``final``: every one left): ``n`` and
        :data:`FIELDS`; counted into :meth:`summary`."""
        if not len(self.waiting):
            return {}
        j = self.waiting.rows["j"]
        slack = math.ceil((2 * self.max_delay_s + SLACK_S) / self.dt_s)
        ready = (np.ones(len(j), bool) if final else
                 (j + slack <= self.seen["fwd"]) & (j + self.D + slack <= self.seen["bwd"]))
        R = self.waiting.take_while(ready)
        if not n_rows(R):
            return {}
        n, j = R["n"], R["j"]
        d_b = np.array([self.delay["bwd"].get(s + self.D, math.nan) for s in j.tolist()])
        d_f = np.array([self.delay["fwd"].get(s, math.nan) for s in j.tolist()])
        estimate, expected = (n - j) * self.dt_s, self.D * self.dt_s + d_b
        lag = (estimate - expected) / self.dt_s
        lag = lag[np.isfinite(lag)]
        self.lag.add(lag)
        self.within += int(np.sum((lag >= WITHIN[0]) & (lag <= WITHIN[1])))
        oldest = int(self.waiting.rows["j"][0]) if len(self.waiting) else int(j[-1])
        for direction, cut in (("fwd", oldest - slack), ("bwd", oldest + self.D - slack)):
            table = self.delay[direction]
            for t in [t for t in table if t < cut]:
                del table[t]
        return {"n": n, "estimate_s": estimate, "expected_s": expected, "applied_s": d_f + d_b}

    def summary(self) -> dict[str, Any]:
        """The estimate's lag behind the applied round trip, in ticks: percentiles and how often
        within one tick."""
        h = self.lag
        if h.n == 0:
            return {"ticks": 0}
        return {"ticks": h.n, "lag_ticks_p50": h.percentile(50), "lag_ticks_p99": h.percentile(99),
                "lag_ticks_min": h.min, "lag_ticks_max": h.max, "within_one_tick": self.within / h.n}
