"""Percentiles of a long stream in fixed memory: counts in log-spaced bins.

A real-time process runs for hours at up to 1 kHz; keeping every period error
to report its p99 at the end would grow its memory by tens of bytes a tick.
:class:`LogHistogram` keeps counts in bins of equal width in log10 (200 per
decade: each bin spans 1.16 %), so a percentile is known to within 1.16 %
above the true value (it reports the bin's upper edge, never above the
exact maximum, which is kept).  Values below ``lo`` share the first bin.
"""

from __future__ import annotations

import math

import numpy as np


class LogHistogram:
    """Counts of non-negative values in log-spaced bins from ``lo`` to ``hi``.

    Parameters
    ----------
    lo, hi : the range binned logarithmically; values below ``lo`` (e.g. 0) count in
        bin 0, values above ``hi`` in the last bin.
    per_decade : bins per factor of 10.
    """

    def __init__(self, lo: float = 1.0, hi: float = 1e12, per_decade: int = 200):
        if not (0 < lo < hi) or per_decade < 1:
            raise ValueError(f"LogHistogram(lo={lo}, hi={hi}, per_decade={per_decade}): need 0 < lo < hi, ≥ 1 bin")
        self.lo, self.per_decade = lo, per_decade
        self.n_bins = int(math.ceil(math.log10(hi / lo) * per_decade)) + 2
        self.counts = np.zeros(self.n_bins, dtype=np.int64)
        self.n = 0
        self.max = -math.inf

    def add(self, values: np.ndarray) -> None:
        """Count a batch of values."""
        v = np.asarray(values, dtype=np.float64)
        if v.size == 0:
            return
        if np.any(v < 0) or not np.all(np.isfinite(v)):
            raise ValueError("LogHistogram counts finite values ≥ 0 only")
        with np.errstate(divide="ignore"):
            idx = np.floor(np.log10(np.maximum(v, self.lo * 0.5) / self.lo) * self.per_decade) + 1
        idx = np.clip(idx, 0, self.n_bins - 1).astype(np.int64)
        idx[v < self.lo] = 0
        self.counts += np.bincount(idx, minlength=self.n_bins)
        self.n += v.size
        self.max = max(self.max, float(v.max()))

    def add_one(self, value: float) -> None:
        """Count one value: :meth:`add` of a single value without building an array (a tick's latency)."""
        v = float(value)
        if not (0.0 <= v < math.inf):
            raise ValueError("LogHistogram counts finite values ≥ 0 only")
        i = 0 if v < self.lo else min(math.floor(math.log10(v / self.lo) * self.per_decade) + 1, self.n_bins - 1)
        self.counts[i] += 1
        self.n += 1
        if v > self.max:
            self.max = v

    def merged(self, others: "list[LogHistogram]") -> "LogHistogram":
        """A new histogram counting what this one and ``others`` (of the same bins) counted."""
        out = LogHistogram.__new__(LogHistogram)
        out.lo, out.per_decade, out.n_bins = self.lo, self.per_decade, self.n_bins
        out.counts = self.counts + sum((o.counts for o in others), np.zeros_like(self.counts))
        out.n = self.n + sum(o.n for o in others)
        out.max = max([self.max, *(o.max for o in others)])
        return out

    def percentile(self, q: float) -> float:
        """The q-th percentile (0 < q ≤ 100), as the upper edge of its bin; NaN when empty."""
        if self.n == 0:
            return math.nan
        return self.at_rank(max(1, math.ceil(q / 100 * self.n)))

    def at_rank(self, rank: int) -> float:
        """The ``rank``-th smallest value counted (1 ≤ rank ≤ n), as the upper edge of its bin."""
        i = int(np.searchsorted(np.cumsum(self.counts), rank))
        upper = self.lo if i == 0 else self.lo * 10 ** (i / self.per_decade)
        return min(upper, self.max)

    def summary(self, scale: float = 1.0) -> dict[str, float]:
        """p50, p99 and max, each multiplied by ``scale`` (e.g. 1e-3 for ns → µs)."""
        if self.n == 0:
            return {"p50": math.nan, "p99": math.nan, "max": math.nan}
        return {"p50": self.percentile(50) * scale, "p99": self.percentile(99) * scale, "max": self.max * scale}


class SignedLogHistogram:
    """Percentiles of values of either sign in fixed memory: a :class:`LogHistogram` of the
    magnitudes of each sign, exact zeros counted apart, exact minimum and maximum kept.

    A percentile is the edge of its bin farther from zero (within ``10**(1/per_decade)`` of the
    value, 1.16 % at 200 per decade), clipped to the exact extremes; magnitudes below ``lo``
    read as ``±lo``.
    """

    def __init__(self, lo: float = 1e-6, hi: float = 1e9, per_decade: int = 200):
        self.pos = LogHistogram(lo, hi, per_decade)
        self.neg = LogHistogram(lo, hi, per_decade)
        self.zeros = 0
        self.min = math.inf
        self.max = -math.inf

    @property
    def n(self) -> int:
        return self.pos.n + self.neg.n + self.zeros

    def add(self, values: np.ndarray) -> None:
        v = np.asarray(values, dtype=np.float64)
        if v.size == 0:
            return
        if not np.all(np.isfinite(v)):
            raise ValueError("SignedLogHistogram counts finite values only")
        self.pos.add(v[v > 0])
        self.neg.add(-v[v < 0])
        self.zeros += int(np.count_nonzero(v == 0))
        self.min, self.max = min(self.min, float(v.min())), max(self.max, float(v.max()))

    def percentile(self, q: float) -> float:
        """The q-th percentile (0 < q ≤ 100); NaN when empty."""
        if self.n == 0:
            return math.nan
        rank = max(1, math.ceil(q / 100 * self.n))
        if rank <= self.neg.n:               # among the negatives: the (n_neg − rank + 1)-th smallest magnitude
            return max(-self.neg.at_rank(self.neg.n - rank + 1), self.min)
        rank -= self.neg.n
        if rank <= self.zeros:
            return 0.0
        return min(self.pos.at_rank(rank - self.zeros), self.max)

    def summary(self) -> dict[str, float]:
        """p50, p99, min and max; NaN when empty."""
        if self.n == 0:
            return {"p50": math.nan, "p99": math.nan, "min": math.nan, "max": math.nan}
        return {"p50": self.percentile(50), "p99": self.percentile(99), "min": self.min, "max": self.max}
