"""The paper scenario, 20 s, end to end through the offline simulator."""

from functools import lru_cache

import numpy as np
import pytest

from tdpc_net import metrics, profiles
from tdpc_net.scenario import Scenario, to_dict
from tdpc_net.simulator import Simulation, simulate, with_profile_delays

DTS = [0.01, 0.001]
NO_GUARDS = (("controller.eps_v2", 0.0), ("controller.eps_f2", 0.0),
             ("controller.f_pc_max_N", float("inf")), ("controller.v_pc_max_mps", float("inf")))


@lru_cache(maxsize=None)
def run(controller, tf, tb, dt, extra=()):
    sc = Scenario().with_overrides({"controller.name": controller, "delay.tf_s": tf,
                                    "delay.tb_s": tb, "timing.dt_s": dt, **dict(extra)})
    result = simulate(sc)
    return result, metrics.compute(result)


@pytest.mark.parametrize("dt", DTS)
def test_no_delay_observer_stays_exactly_zero(dt):
    result, m = run("none", 0.0, 0.0, dt)
    assert m["round_trip_ticks"] == 0
    assert np.all(result.master["W_J"] == 0.0) and np.all(result.master["W_plus_J"] == 0.0)
    assert m["min_W_J"] == 0.0 and m["final_W_J"] == 0.0
    assert abs(m["final_E_cont_J"]) < 0.05
    assert m["stable"]


@pytest.mark.parametrize("dt", DTS)
def test_delay_without_controller_diverges(dt):
    _, m = run("none", 0.2, 0.3, dt)
    assert m["final_W_true_J"] < -10.0
    assert not m["stable"]


@pytest.mark.parametrize("controller", ["ptdpc", "ptdpc-deriv"])
@pytest.mark.parametrize("dt", DTS)
def test_predictive_tdpc_is_stable_and_passive(controller, dt):
    _, m = run(controller, 0.2, 0.3, dt)
    assert m["stable"]
    assert m["min_W_J"] >= -0.005
    assert m["min_W_true_J"] >= -0.02
    assert m["final_E_cont_J"] >= -0.05
    assert m["network"]["slave_missed"] == 0 and m["network"]["master_stale"] == 0


@pytest.mark.parametrize("controller", ["none", "ptdpc-deriv"])
@pytest.mark.parametrize("dt", DTS)
def test_swapping_the_delay_order_leaves_packet_indexed_results_unchanged(controller, dt):
    a, ma = run(controller, 0.2, 0.3, dt)
    b, mb = run(controller, 0.3, 0.2, dt)
    for name, col in a.master.items():
        if name != "E_m_cont_J":
            np.testing.assert_array_equal(col, b.master[name], err_msg=name)
    # the slave serves the same slots, 10 ms × (Tf difference) later
    sa, sb = a.slave["n"] >= 0, b.slave["n"] >= 0
    common = min(sa.sum(), sb.sum())
    for name in ("n", "v_sd_mps", "f_s_N", "v_s_mps", "E_s_J"):
        np.testing.assert_array_equal(a.slave[name][sa][:common], b.slave[name][sb][:common])
    for key in ("min_W_J", "final_W_J"):
        assert ma[key] == mb[key]


@pytest.mark.parametrize("controller", ["ptdpc", "ptdpc-deriv"])
def test_without_guards_and_caps_the_controlled_run_misbehaves(controller):
    """docs/design.md §1.4: dividing by a tiny predicted force makes v_PC explode."""
    _, guarded = run(controller, 0.2, 0.3, 0.01)
    _, bare = run(controller, 0.2, 0.3, 0.01, NO_GUARDS)
    assert guarded["stable"] and guarded["peak_v_pc_mps"] <= 0.5
    assert bare["peak_v_pc_mps"] > 10.0          # tens of m/s for a 0.24 m/s command
    assert not bare["stable"]
    assert bare["rms_track_mps"] > 5 * guarded["rms_track_mps"]


def test_master_confirmed_W_true_equals_the_offline_recomputation():
    result, _ = run("ptdpc-deriv", 0.2, 0.3, 0.01)
    slots, W_true = metrics.network_energy(result)
    M = result.master
    confirmed = M["W_true_n"] >= 0
    idx = M["W_true_n"][confirmed]
    np.testing.assert_allclose(M["W_true_J"][confirmed], W_true[idx], rtol=1e-9, atol=1e-12)


def test_prediction_horizon_is_the_round_trip():
    result, m = run("ptdpc-deriv", 0.2, 0.3, 0.01)
    assert m["round_trip_ticks"] == 50
    assert np.all(result.master["horizon"][50:] == 50)
    # after start-up the prediction is good to a few percent of the ~0.15 N force
    assert m["rms_f_pred_settled_N"] < 0.005


def test_any_delay_model_plugs_in():
    class EveryOtherDropped:
        def __init__(self):
            self.k = 0

        def sample(self, stamp_ns):
            self.k += 1
            return () if self.k % 2 else ((300_000_000, 0),)

    sc = Scenario().with_overrides({"timing.duration_s": 2.0})
    result = simulate(sc, backward=EveryOtherDropped())
    assert result.counts["bwd_dropped"] == result.counts["bwd_sent"] // 2 + result.counts["bwd_sent"] % 2
    assert result.counts["master_stale"] == 0
    assert np.all(np.isfinite(result.master["W_plus_J"]))


def test_the_prediction_horizon_is_the_measured_round_trip_and_follows_a_delay_step():
    """The master predicts over k = n − newest echoed slot: D + Tb, measured, never configured.

    time-varying: the backward delay steps 300 → 250 ms at 8 s (fifo order), so the first
    packet sent after the step is due at 8.25 s and delivered at 8.29 s, behind the last
    one sent before it.
    """
    from tdpc_net import profiles
    prof = profiles.load("time-varying")
    r = simulate(Scenario().with_overrides({"timing.duration_s": 12.0}), profile=prof)
    h, D = r.master["horizon"], r.playout_ticks
    before, after = D + 30, D + 25
    assert np.all(h[100:800] == before)
    first_after = 800 + int(np.flatnonzero(h[800:] == after)[0])   # (start-up counts up through it)
    assert 825 <= first_after <= 829 + 3                     # within a few ticks of its arrival
    assert np.all(h[first_after:] == after)


@pytest.mark.parametrize("controller, profile", [("ptdpc-anchored", None), ("tdpn", "jitter"),
                                                 ("wave", "lossy"), ("ptdpc-deriv", "time-varying")])
def test_a_run_advanced_in_stretches_is_the_run_of_that_length_to_the_bit(controller, profile):
    sc = Scenario().with_overrides({"controller.name": controller, "timing.duration_s": 3.0})
    prof = profiles.load(profile) if profile else None
    if prof is not None:
        sc = with_profile_delays(sc, prof)
    whole = simulate(sc, profile=prof)
    sim = Simulation(sc.with_overrides({"timing.duration_s": 7.0}), profile=prof)
    for until in (1, 137, 137, 300, 100):             # a stretch back in time runs nothing
        sim.advance(until)
    part = sim.result()
    assert sim.tick == 300 and part.scenario.n_ticks == 300 and to_dict(part.scenario) == to_dict(sc)
    for side in ("master", "slave"):
        a, b = getattr(whole, side), getattr(part, side)
        assert a.keys() == b.keys()
        for k in a:
            assert np.array_equal(a[k], b[k], equal_nan=True), (side, k)
    assert (part.final_E_m_cont_J, part.final_E_s_cont_J, part.counts) == \
        (whole.final_E_m_cont_J, whole.final_E_s_cont_J, whole.counts)
    sim.advance(700)                                   # and it runs on
    assert sim.result().scenario.n_ticks == 700
