"""Wave variables: the transformation in closed form, and passivity for constant delay."""

import math
from functools import lru_cache

import numpy as np
import pytest

from tdpc_net.controllers import registry
from tdpc_net import metrics
from tdpc_net.controllers import wave
from tdpc_net.scenario import Scenario
from tdpc_net.simulator import simulate

RNG = np.random.default_rng(6)


@pytest.mark.parametrize("b", [0.3, 1.0, 7.5])
def test_the_power_into_the_channel_is_half_the_difference_of_the_squared_waves(b):
    for v_m, v_in, u_in, f_s in RNG.normal(size=(50, 4)):
        f_md, u = wave.master(b, v_m, v_in)
        assert f_md * v_m == pytest.approx(0.5 * (u * u - v_in * v_in), abs=1e-12)
        assert u == pytest.approx((f_md + b * v_m) / math.sqrt(2 * b))     # u = (F + b·ẋ)/√(2b)
        v_sd, v = wave.slave(b, u_in, f_s)
        assert f_s * v_sd == pytest.approx(0.5 * (u_in * u_in - v * v), abs=1e-12)
        assert u_in == pytest.approx((f_s + b * v_sd) / math.sqrt(2 * b))
        assert v == pytest.approx((f_s - b * v_sd) / math.sqrt(2 * b))    # v = (F − b·ẋ)/√(2b)


@lru_cache(maxsize=None)
def run(tf, tb, filter_hz=5.0, b=1.0, duration=20.0):
    sc = Scenario().with_overrides({"controller.name": "wave", "wave.b_Nspm": b,
                                    "wave.filter_hz": filter_hz, "delay.tf_s": tf,
                                    "delay.tb_s": tb, "timing.duration_s": duration})
    r = simulate(sc)
    return r, metrics.compute(r)


DELAYS = [(0.0, 0.0), (0.2, 0.3), (0.3, 0.2), (0.5, 0.5)]


@pytest.mark.parametrize("tf, tb", DELAYS)
@pytest.mark.parametrize("b", [0.5, 1.0, 3.0])
def test_wave_is_passive_and_stable_for_constant_delay(tf, tb, b):
    r, m = run(tf, tb, b=b)
    _, W_true = metrics.network_energy(r)
    assert W_true.min() >= -1e-12
    assert m["passive"] and m["stable"]


@pytest.mark.parametrize("tf, tb", DELAYS[1:])
def test_unfiltered_the_network_energy_is_the_energy_of_the_backward_waves_in_flight(tf, tb):
    """Without the filter every wave is used exactly once: W_true(j) = ½ΔT·Σ of the last k+1 waves."""
    r, _ = run(tf, tb, filter_hz=math.inf, duration=3.0)
    M, S, dt = r.master, r.slave, r.scenario.timing.dt_s
    k = int(M["horizon"][-1]) + 1            # the backward packet of slot j carries the wave of j − 1
    assert np.all(M["horizon"][k + 1:] == k - 1)
    v_s = S["v_sqrtW"][S["n"] >= 0]
    N = len(M["n"])
    np.testing.assert_array_equal(M["v_sqrtW"][k:], v_s[: N - k])          # v used = v sent, k ticks on
    np.testing.assert_array_equal(S["u_sqrtW"][S["n"] >= 0], M["u_sqrtW"][: len(v_s)])   # u likewise
    slots, W_true = metrics.network_energy(r)
    e = 0.5 * dt * np.cumsum(v_s ** 2)
    in_flight = e - np.concatenate([np.zeros(k), e[:-k]])
    np.testing.assert_allclose(W_true, in_flight[: len(W_true)], rtol=1e-9, atol=1e-12)


def test_without_the_wave_filter_the_sampled_loop_goes_unstable():
    """A wave round trip of one tick reflects at Nyquist between the sampled device and the slave
    loop; the discrete network stays passive (W_true ≥ 0) while the continuous energy runs away."""
    r, m = run(0.0, 0.0, filter_hz=math.inf, duration=5.0)
    assert not m["stable"]
    assert m["min_W_true_J"] >= -1e-9 and m["final_E_cont_J"] < -1.0
    assert run(0.0, 0.0, duration=5.0)[1]["stable"]


def test_no_wave_survives_the_safe_state():
    """After a fault the held waves start from 0: the slave yields to its force (v_sd = −f_s/b),
    the master shows its device's damping alone — no wave from before the fault is used again."""
    from tdpc_net.master import MasterCore
    from tdpc_net.messages import BackwardPacket, ForwardPacket
    from tdpc_net.slave import SlaveCore

    sc = Scenario().with_overrides({"controller.name": "wave", "delay.playout_ticks": 0,
                                    "delay.tf_s": 0.0, "delay.tb_s": 0.0})
    s = SlaveCore(sc, control=registry.slave(sc))
    for m in range(20):
        s.actuate(m, [ForwardPacket(m, 0.0, 0.0, 0.0, 0.5)])
    assert s.actuate(20, [], safe=True).v_sd_mps == 0.0
    rec = s.actuate(21, [])                               # a missed slot right after the fault
    assert rec.missed and rec.u_sqrtW == 0.0
    assert rec.v_sd_mps == pytest.approx(-rec.f_s_N / sc.wave.b_Nspm)
    mc = MasterCore(sc, control=registry.master(sc))
    mc.plant.v_m = 0.1
    for n in range(5):
        mc.step(n, [BackwardPacket(n, 0.2, 0.0, n - 1, 0.0, 0.0, 0.0, 0.0, 0.8)])
    mc.safe(5)
    _, rec = mc.step(6)
    assert rec.v_sqrtW == 0.0 and rec.f_md_N == pytest.approx(sc.wave.b_Nspm * rec.v_m_mps)
