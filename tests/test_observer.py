import pytest

from tdpc_net.controllers.observer import PassivityObserver


def test_equation_20_by_hand():
    obs = PassivityObserver(dt_s=0.01)
    # W(1) = 0 + 0.01·(0.3 − 0.5) = −0.002
    W = obs.observe(P_m_W=0.3, P_s_W=-0.5)
    assert W == pytest.approx(-0.002)
    assert obs.W_plus_J == 0.0  # not booked until the correction
    # α_s f̂² = 0.2 W dissipated: W⁺ = −0.002 + 0.01·0.2 = 0
    assert obs.correct(W, dissipated_W=0.2) == pytest.approx(0.0, abs=1e-18)
    # next tick starts from W⁺
    assert obs.observe(0.1, 0.0) == pytest.approx(0.001)


def test_lossless_channel_stays_at_zero_exactly():
    obs = PassivityObserver(dt_s=0.001)
    for k in range(1000):
        p = 0.37 * (k % 7 - 3)
        obs.correct(obs.observe(p, -p), 0.0)
    assert obs.W_plus_J == 0.0
