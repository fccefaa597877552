"""Sketches of a long run by parts: what a percentile over a *part* of the run needs, in fixed memory.

The ``stable`` metric compares the 99th percentile of |v| over the second and the
last quarter of the run, and ``round_trip_ticks`` is the median horizon over its
second half (docs/metrics.md).  Where those parts begin is known only once the run
has ended — a stopped run is shorter than planned — so :class:`Segments` keeps one
sketch per segment of the planned run: 64 equal segments, with the planned run's
quarter and half boundaries as extra edges, so that a run that ends as planned is
cut exactly where the whole-run metric cuts it.  A run that ends early is cut at the
edge nearest to each boundary (at most 1/128 of the planned run away).
"""

from __future__ import annotations

from collections import Counter
from typing import Callable, Generic, TypeVar

import numpy as np

from ..histogram import LogHistogram

#: equal segments of the planned run
N_SEGMENTS = 64

S = TypeVar("S")


def planned_edges(n_planned: int) -> np.ndarray:
    """Segment edges over rows [0, n_planned): 64 equal parts plus the quarter and half boundaries."""
    n = max(int(n_planned), 1)
    q = n // 4
    edges = {round(i * n / N_SEGMENTS) for i in range(N_SEGMENTS + 1)} | {q, 2 * q, n // 2, n - q}
    return np.array(sorted(edges), dtype=np.int64)


class Segments(Generic[S]):
    """One sketch per segment of a run's rows (row index 0, 1, … of one side, in order).

    Parameters
    ----------
    n_planned : the rows the run is planned to have; rows past them go into further
        segments of the same mean width.
    new : makes an empty sketch.
    add : counts a batch of values into a sketch.
    """

    def __init__(self, n_planned: int, new: Callable[[], S], add: Callable[[S, np.ndarray], None]):
        self.edges = planned_edges(n_planned)
        self.width = max(1, int(self.edges[-1]) // N_SEGMENTS)
        self.new, self._add = new, add
        self.sketches: dict[int, S] = {}
        self.rows = 0

    def _segment(self, rows: np.ndarray) -> np.ndarray:
        last = int(self.edges[-1])
        inside = np.searchsorted(self.edges, rows, side="right") - 1
        beyond = len(self.edges) - 1 + (rows - last) // self.width
        return np.where(rows < last, inside, beyond)

    def start(self, k: int) -> int:
        """The first row of segment k."""
        n_in = len(self.edges) - 1
        return int(self.edges[k]) if k < n_in else int(self.edges[-1]) + (k - n_in) * self.width

    def add(self, values: np.ndarray) -> None:
        """The next rows' values, in order."""
        rows = np.arange(self.rows, self.rows + len(values))
        self.rows += len(values)
        seg = self._segment(rows)
        for k in np.unique(seg).tolist():
            if k not in self.sketches:
                self.sketches[k] = self.new()
            self._add(self.sketches[k], values[seg == k])

    def nearest_edge(self, row: int) -> int:
        """The segment whose start is nearest to ``row`` (ties: the earlier)."""
        k = int(self._segment(np.array([row]))[0])
        return k + 1 if row - self.start(k) > self.start(k + 1) - row else k

    def between(self, a: int, b: int) -> list[S]:
        """The sketches of rows [a, b), each boundary moved to its nearest segment edge."""
        lo, hi = self.nearest_edge(a), self.nearest_edge(b)
        return [self.sketches[k] for k in range(lo, hi) if k in self.sketches]


def level_segments(n_planned: int) -> Segments[LogHistogram]:
    """|v| by segment, for the quarter levels of ``stable`` (1e-9 to 1e3 m/s, 1.16 % bins; a value that
    is not finite is left out: the run is then not ``stable`` on that alone)."""
    return Segments(n_planned, lambda: LogHistogram(1e-9, 1e3), lambda h, v: h.add(np.abs(v[np.isfinite(v)])))


def count_segments(n_planned: int) -> Segments[Counter]:
    """Integer values by segment (the horizon in ticks), counted exactly."""
    return Segments(n_planned, Counter, lambda c, v: c.update(np.asarray(v, dtype=np.int64).tolist()))


def counted_median(counters: list[Counter]) -> float:
    """``np.median`` of the integers the counters counted; NaN when they counted none."""
    total: Counter[int] = Counter()
    for c in counters:
        total.update(c)
    n = sum(total.values())
    if n == 0:
        return float("nan")
    values = sorted(total)
    cum = np.cumsum([total[v] for v in values])
    lo = values[int(np.searchsorted(cum, (n - 1) // 2 + 1))]
    hi = values[int(np.searchsorted(cum, n // 2 + 1))]
    return (lo + hi) / 2
