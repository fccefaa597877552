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

Nothing here reads a clock: the relay's delays come from its recording, on
the ``time`` timeline ``stamp − t0``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: the columns of ``/run/network/round_trip`` (on the master's tick)
FIELDS = ("estimate_s", "expected_s", "applied_s")


def by_tick(time_ns: np.ndarray, delay_s: np.ndarray, dt_ns: int) -> dict[int, float]:
    """The relay's applied delay per sender tick (a message stamped during tick m), first copy only."""
    ticks, first = np.unique(np.asarray(time_ns, dtype=np.int64) // dt_ns, return_index=True)
    return dict(zip(ticks.tolist(), np.asarray(delay_s)[first].tolist()))


def round_trip(master: dict[str, np.ndarray], *, dt_ns: int, playout_ticks: int,
               fwd: dict[int, float], bwd: dict[int, float]) -> dict[str, np.ndarray]:
    """Per master tick with an echoed slot: n, k·ΔT, D·ΔT + d_bwd(j), d_fwd(j) + d_bwd(j)."""
    n = np.asarray(master["n"], dtype=np.int64)
    j = n - np.asarray(master["horizon"], dtype=np.int64)
    keep = (j >= 0) & ~np.asarray(master["safe"], dtype=bool)
    n, j = n[keep], j[keep]
    dt_s = dt_ns * 1e-9
    d_b = np.array([bwd.get(s + playout_ticks, math.nan) for s in j.tolist()])
    d_f = np.array([fwd.get(s, math.nan) for s in j.tolist()])
    return {"n": n, "estimate_s": (n - j) * dt_s, "expected_s": playout_ticks * dt_s + d_b,
            "applied_s": d_f + d_b}


def summary(rt: dict[str, np.ndarray], dt_s: float) -> dict[str, Any]:
    """The estimate's lag behind the applied round trip, in ticks: percentiles and how often ≤ 1."""
    lag = (rt["estimate_s"] - rt["expected_s"]) / dt_s
    lag = lag[np.isfinite(lag)]
    if lag.size == 0:
        return {"ticks": 0}
    return {"ticks": int(lag.size),
            "lag_ticks_p50": float(np.percentile(lag, 50)), "lag_ticks_p99": float(np.percentile(lag, 99)),
            "lag_ticks_min": float(lag.min()), "lag_ticks_max": float(lag.max()),
            "within_one_tick": float(np.mean((lag >= -0.05) & (lag <= 1.05)))}


def from_recorded(recorded: Any, master: dict[str, np.ndarray], *, dt_ns: int,
                  playout_ticks: int) -> dict[str, np.ndarray] | None:
    """:func:`round_trip` with the relay's delays from a real-time recording; None without a relay."""
    series = {d: recorded.series.get(f"/relay/{d}/delay") for d in ("fwd", "bwd")}
    if any(s is None for s in series.values()):
        return None
    fwd, bwd = (by_tick(s["@time_ns"], s["applied_delay_s"], dt_ns) for s in (series["fwd"], series["bwd"]))
    return round_trip(master, dt_ns=dt_ns, playout_ticks=playout_ticks, fwd=fwd, bwd=bwd)
