import math

import numpy as np
import pytest

from tdpc_net.histogram import LogHistogram


@pytest.mark.parametrize("dist", ["lognormal", "exponential", "with_zeros"])
def test_percentiles_are_within_one_bin_above_the_exact_ones(dist):
    rng = np.random.default_rng(3)
    x = {"lognormal": rng.lognormal(8, 1.5, 100_000), "exponential": rng.exponential(2e4, 100_000),
         "with_zeros": np.r_[np.zeros(5000), rng.exponential(50.0, 20_000)]}[dist]
    h = LogHistogram()
    for chunk in np.array_split(x, 37):
        h.add(chunk)
    assert h.n == x.size and h.max == x.max()
    for q in (50, 90, 99, 99.9):
        exact = np.percentile(x, q, method="inverted_cdf")
        got = h.percentile(q)
        assert exact <= got <= max(exact * 10 ** (1 / 200), 1.0) + 1e-9, (q, exact, got)


def test_empty_single_and_bad_input():
    h = LogHistogram()
    assert math.isnan(h.percentile(50)) and math.isnan(h.summary()["p99"])
    h.add(np.array([1500.0]))
    assert h.summary(1e-3) == {"p50": 1.5, "p99": 1.5, "max": 1.5}
    with pytest.raises(ValueError, match="finite values ≥ 0"):
        h.add(np.array([-1.0]))
    with pytest.raises(ValueError, match="need 0 < lo < hi"):
        LogHistogram(lo=0.0)


def test_one_value_at_a_time_counts_as_a_batch_does():
    rng = np.random.default_rng(5)
    x = np.r_[np.zeros(100), rng.lognormal(8, 3, 20_000).astype(np.int64), 10**13]    # below lo, spread, above hi
    batch, single = LogHistogram(), LogHistogram()
    batch.add(x)
    for v in x:
        single.add_one(int(v))
    assert np.array_equal(single.counts, batch.counts) and (single.n, single.max) == (batch.n, batch.max)
    for bad in (-1, math.nan, math.inf):
        with pytest.raises(ValueError, match="finite values ≥ 0"):
            single.add_one(bad)
