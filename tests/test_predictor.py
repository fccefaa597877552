import numpy as np
import pytest

from tdpc_net.history import SlotHistory
from tdpc_net.controllers.predictor import ArxPredictor, predict_plain

THETA = (-2.2, 1.57, -0.36, 0.5, -0.3, 0.1)


def filled(cap, n, seed=0):
    rng = np.random.default_rng(seed)
    f, v = SlotHistory(cap), SlotHistory(cap)
    for j in range(-3, n):
        f[j], v[j] = rng.normal(), rng.normal()
    return f, v


@pytest.mark.parametrize("k", [0, 1, 2, 5, 12, 13, 50, 200, 500, 1000])
def test_fast_predictor_equals_plain_recursion(k):
    cap = 1024
    f, v = filled(cap, 2900)           # the window wraps around the ring several times
    p = ArxPredictor(f_max_N=10.0)
    for n in (k + 3, 1500, 2899):
        fast = p.predict_raw(THETA, f, v, n - k, n)
        plain = predict_plain(THETA, f, v, n - k, n) if k else f[n]
        assert fast == pytest.approx(plain, abs=1e-9, rel=1e-9)


def test_hand_computed_horizons():
    f, v = SlotHistory(64), SlotHistory(64)
    for j in range(10):
        f[j], v[j] = 100.0 + j, float(j)
    p = ArxPredictor(f_max_N=1e9)
    # f(j) = v(j−1): the k-step prediction is the last input, v(n−1)
    assert p.predict_raw((0, 0, 0, 1, 0, 0), f, v, 3, 9) == 8.0
    # f(j) = f(j−1) + 2 v(j−1): an integrator, f̂(n) = f(j0) + 2 Σ v(j0 … n−1)
    theta = (-1.0, 0, 0, 2.0, 0, 0)
    for n in (4, 9):
        assert p.predict_raw(theta, f, v, 3, n) == 103.0 + 2 * sum(range(3, n))
    # zero horizon: the measurement itself
    assert p.predict_raw(theta, f, v, 7, 7) == 107.0
    # a 20-step integrator horizon takes the C path
    g, w = SlotHistory(64), SlotHistory(64)
    for j in range(40):
        w[j] = 1.0
    assert p.predict_raw(theta, g, w, 5, 25) == pytest.approx(40.0)


def test_saturation():
    p = ArxPredictor(f_max_N=2.0)
    assert p.saturate(5.0) == 2.0 and p.saturate(-7.0) == -2.0 and p.saturate(0.3) == 0.3
    assert p.saturate(float("inf")) == 2.0
    assert p.saturate(float("nan")) == 0.0


def test_the_filter_is_scipy_s_own_and_loads_without_all_of_scipy_signal():
    import subprocess
    import sys
    # in a fresh interpreter: loading the filter leaves scipy.signal unimported (1.5 s of a start-up)
    code = ("import sys; from tdpc_net.controllers.predictor import linear_filter; f = linear_filter(); "
            "print(f.__name__, 'scipy.signal' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.split() == ["_linear_filter", "False"]
    from scipy.signal import lfilter

    from tdpc_net.controllers.predictor import linear_filter
    rng = np.random.default_rng(3)
    b, a, x, zi = rng.normal(size=4), np.array([1.0, *THETA[:3]]), rng.normal(size=500), rng.normal(size=3)
    y, zf = linear_filter()(b, a, x, -1, zi)
    y_ref, zf_ref = lfilter(b, a, x, zi=zi)
    assert np.array_equal(y, y_ref) and np.array_equal(zf, zf_ref)      # the same C routine: bit for bit
