import numpy as np
import pytest

from tdpc_net import metrics
from tdpc_net.master import MASTER_FIELDS
from tdpc_net.scenario import Scenario
from tdpc_net.simulator import SimResult
from tdpc_net.slave import SLAVE_FIELDS

#: the scenario with the paper's controller (Fig. 6), which these tests were written for
PAPER = Scenario().with_overrides({"controller.name": "ptdpc-deriv"})


def synthetic():
    """Three master ticks, slave with D = 1: slots 0 and 1 served."""
    sc = PAPER.with_overrides({"delay.tf_s": 0.01, "delay.playout_ticks": 1,
                                    "timing.duration_s": 0.03})
    M = {k: np.zeros(3) for k in MASTER_FIELDS}
    S = {k: np.zeros(3) for k in SLAVE_FIELDS}
    M["n"] = np.arange(3)
    M["case"] = np.array([0, 2, 6])
    M["clipped"] = np.array([False, True, False])
    M["guarded"] = np.zeros(3, bool)
    M["f_m_N"] = np.array([1.0, 2.0, 3.0])
    M["v_m_mps"] = np.array([0.5, 0.5, 0.5])
    M["f_hat_N"] = np.array([0.9, 2.2, 0.0])
    M["W_plus_J"] = np.array([0.0, -0.001, 0.002])
    M["W_table_J"] = np.array([0.0, 0.0, 0.002])
    M["v_pc_mps"] = np.array([0.0, -0.3, 0.1])
    M["W_true_n"] = np.array([-2, -1, 0])          # tick n shows the f_s of slot W_true_n + 1
    S["n"] = np.array([-1, 0, 1])
    S["f_s_N"] = np.array([0.0, 1.0, 2.0])
    S["f_s_true_N"] = S["f_s_N"].copy()            # a perfect sensor
    S["contact"] = np.ones(3, bool)                # permanent contact
    S["v_sd_mps"] = np.array([0.0, 0.4, 0.6])
    S["v_s_mps"] = np.array([0.0, 0.3, 0.5])
    return SimResult(sc, M, S, 0.02, 0.015, {"fwd_sent": 3})


def test_network_energy_by_hand():
    slots, W = metrics.network_energy(synthetic())
    np.testing.assert_array_equal(slots, [0, 1])
    # ΔT·[f_m v_m − f_s v_sd]: 0.01·(0.5 − 0.4) = 0.001, then + 0.01·(1.0 − 1.2)
    np.testing.assert_allclose(W, [0.001, -0.001])


def test_summary_by_hand():
    m = metrics.compute(synthetic())
    assert m["min_W_true_J"] == pytest.approx(-0.001) and m["final_W_true_J"] == pytest.approx(-0.001)
    assert m["min_W_J"] == pytest.approx(-0.001) and m["final_W_J"] == pytest.approx(0.002)
    assert m["final_E_cont_J"] == pytest.approx(0.005)
    assert m["rms_track_mps"] == pytest.approx(np.sqrt((0.2**2 + 0.0**2) / 2))
    assert m["rms_f_pred_N"] == pytest.approx(np.sqrt((0.1**2 + 0.2**2) / 2))
    assert m["rms_force_transparency_N"] == pytest.approx(1.0)      # f_m 2 − f_s 1, 3 − 2
    assert m["peak_v_pc_mps"] == pytest.approx(0.3)
    assert m["pc_activations"] == 2
    assert m["case_counts"] == {"1": 0, "2": 1, "3": 0, "4": 0, "5": 0, "6": 1,
                                "clipped_negative_alpha": 1, "unmatched_negative_W": 0, "guarded": 0}
    assert m["case_min_residual_W_J"]["6"] == pytest.approx(0.002)
    assert m["case_min_residual_W_J"]["1"] is None
    assert m["stable"] and m["network"] == {"fwd_sent": 3}


def test_the_continuous_energy_is_judged_at_every_tick_and_at_the_end():
    r = synthetic()
    r.master["E_in_m_J"] = np.array([0.0, 0.06, 0.12])          # the bound: −1.2 mJ; W_true −1 mJ
    r.master["E_m_cont_J"] = np.array([0.0, 0.002, 0.004])     # ∫ f_m v_m up to t_m
    r.slave["E_s_cont_J"] = np.array([0.0, 0.0041, 0.004])     # ∫ f_s v_sd up to t_m
    ticks, E = metrics.continuous_energy(r)
    np.testing.assert_array_equal(ticks, [0, 1, 2, 3])
    np.testing.assert_allclose(E, [0.0, -0.0021, 0.0, 0.005])  # the end: 0.02 − 0.015
    m = metrics.compute(r)
    assert m["passive_bound_J"] == pytest.approx(-0.0012)
    assert m["min_E_cont_J"] == pytest.approx(-0.0021) and m["min_E_cont_t_s"] == pytest.approx(0.01)
    assert m["passive_W_true"] and not m["passive_E_cont"] and not m["passive"]
    assert not m["energies_disagree"]                           # −1 and −2.1 mJ: within 1.2 mJ
    r.slave["E_s_cont_J"][1] = 0.0045
    m = metrics.compute(r)
    assert m["min_E_cont_J"] == pytest.approx(-0.0025) and m["energies_disagree"]
    r.slave["E_s_cont_J"][1] = np.nan
    assert np.isnan(metrics.compute(r)["min_E_cont_J"]) and not metrics.compute(r)["passive"]


def test_the_end_of_the_run_counts_and_a_run_that_never_dips_has_its_minimum_at_0():
    r = synthetic()
    assert metrics.compute(r)["min_E_cont_J"] == 0.0 and metrics.compute(r)["min_E_cont_t_s"] == 0.0
    r.final_E_s_cont_J = 0.0215                                  # ends 1.5 mJ below: t = 3 ΔT
    m = metrics.compute(r)
    assert m["min_E_cont_J"] == pytest.approx(-0.0015) and m["min_E_cont_t_s"] == pytest.approx(0.03)


def test_the_slave_s_own_corrections_count_and_a_tdpn_run_has_two_observers():
    r = synthetic()
    r.slave["v_pc_slave_mps"] = np.array([0.0, 0.0, -0.4])
    r.slave["W_slave_J"] = np.array([0.0, -0.003, 0.0])
    m = metrics.compute(r)
    assert m["peak_v_pc_mps"] == pytest.approx(0.4) and m["pc_activations"] == 3
    assert m["min_W_J"] == pytest.approx(-0.001)                   # a Table I run: the master's observer
    r.scenario = r.scenario.with_overrides({"controller.name": "tdpn"})
    m = metrics.compute(r)
    assert m["min_W_J"] == pytest.approx(-0.003) and np.isnan(m["rms_f_pred_N"])


def test_force_transparency_finds_the_slot_by_its_index_across_a_dead_slave_s_gap():
    r = synthetic()
    r.slave["n"] = np.array([-1, 0, 2])                 # slot 1's row died with its slave process
    r.master["W_true_n"] = np.array([-1, 0, 1])         # ticks show slots 0, 1, 2
    # tick 0: f_m 1 − f_s(0) 1 = 0; tick 1: slot 1 unknown; tick 2: f_m 3 − f_s(2) 2 = 1
    assert metrics.compute(r)["rms_force_transparency_N"] == pytest.approx(np.sqrt(0.5))


def test_unbounded_or_non_finite_motion_is_not_stable():
    r = synthetic()
    r.slave["v_s_mps"][1] = 2.5          # above 10·0.24 + 0.05
    assert not metrics.compute(r)["stable"]
    r = synthetic()
    r.master["W_J"][1] = np.nan
    assert not metrics.compute(r)["stable"]


def test_a_diverged_raw_prediction_is_not_motion():
    r = synthetic()
    r.master["f_hat_raw_N"][1] = np.nan           # a long horizon of a diverged model; saturated to 0
    assert metrics.compute(r)["stable"]
    r.master["f_hat_N"][1] = np.nan               # what the controller used: that is not finite
    assert not metrics.compute(r)["stable"]


def test_growing_motion_is_not_stable_a_bounded_burst_is():
    r = synthetic()
    r.slave["v_s_mps"] = np.array([0.0, 0.3, 0.3])
    r.master["v_m_mps"] = np.array([0.2, 0.3, 0.44])   # second quarter 0.3, last 0.44
    m = metrics.compute(r)
    assert m["v_growth_last_vs_second_quarter"] == pytest.approx(0.44 / 0.3)
    assert m["stable"]                                  # 1.47 ≤ 1.5
    r.master["v_m_mps"][2] = 0.46
    assert not metrics.compute(r)["stable"]             # 1.53 > 1.5
    r = synthetic()
    r.slave["v_s_mps"] = np.array([2.0, 0.2, 0.2])      # a start-up burst, then calm
    assert metrics.compute(r)["stable"]


def test_nan_propagates_and_empty_windows_are_nan():
    r = synthetic()
    r.master["W_plus_J"][1] = np.nan
    m = metrics.compute(r)
    assert np.isnan(m["min_W_J"]) and not m["stable"]
    # the synthetic run is 30 ms long: nothing after the 5 s start-up
    assert np.isnan(metrics.compute(synthetic())["rms_track_settled_mps"])


def quiet(n: int, v_m: np.ndarray, v_s: np.ndarray):
    """n ticks at D = 0 with only the velocities moving."""
    sc = PAPER.with_overrides({"delay.tf_s": 0.0, "delay.tb_s": 0.0, "delay.playout_ticks": 0,
                                    "timing.duration_s": n * 0.01})
    M = {k: np.zeros(n) for k in MASTER_FIELDS}
    S = {k: np.zeros(n) for k in SLAVE_FIELDS}
    M["n"], S["n"], S["m"] = np.arange(n), np.arange(n), np.arange(n)
    M["v_m_mps"], S["v_s_mps"] = v_m, v_s
    return SimResult(sc, M, S, 0.0, 0.0, {})


def test_a_short_burst_in_the_last_quarter_is_not_growth_a_growing_envelope_is():
    n = 4000
    wave = 0.2 * np.sin(np.arange(n) / 50.0)
    burst = wave.copy()
    burst[3900:3905] = 0.9                              # 5 ticks, 0.5 % of a quarter: a transient
    m = metrics.compute(quiet(n, wave, burst))
    assert m["stable"] and m["peak_v_s_mps"] == 0.9 and m["v_growth_last_vs_second_quarter"] < 1.0
    growing = wave * np.linspace(1.0, 6.0, n)           # the envelope grows ~1.7× between the quarters
    m = metrics.compute(quiet(n, wave, growing))
    assert not m["stable"] and m["v_growth_last_vs_second_quarter"] > 1.5


def test_chatter_is_the_rms_above_5_hz_after_the_start_up_in_closed_form():
    from tdpc_net.metrics import chatter
    for dt in (0.01, 0.001):
        t = np.arange(0.0, 20.0, dt)
        command = 0.24 * np.sin(2 * np.pi * 2.0 * t)               # the operator's 2 Hz: not chatter
        assert chatter(command, dt, 5.0) < 2e-4
        fast = 0.01 * np.sin(2 * np.pi * 20.0 * t)
        assert chatter(command + fast, dt, 5.0) == pytest.approx(0.01 / np.sqrt(2), rel=2e-3)
        burst = np.where(t < 4.0, fast, 0.0)                       # only during the start-up
        assert chatter(command + burst, dt, 5.0) < 2e-4
    assert np.isnan(chatter(np.zeros(100), 0.01, 5.0))             # a run shorter than the start-up


def contact_run(n: int, contact: np.ndarray, f_true: np.ndarray, *, x_m=None, x_s=None, controller="ptdpc-deriv"):
    """n ticks at D = 0 (10 ms) with a contact state, a true force and positions."""
    r = quiet(n, np.zeros(n), np.zeros(n))
    r.scenario = r.scenario.with_overrides({"controller.name": controller})
    r.slave["contact"], r.slave["f_s_true_N"] = contact.astype(bool), f_true
    r.slave["f_s_N"] = f_true
    r.master["x_m_m"] = np.zeros(n) if x_m is None else x_m
    r.slave["x_s_m"] = np.zeros(n) if x_s is None else x_s
    r.slave["K_env_Npm"] = np.full(n, 5.0)
    return r


def test_the_peak_impulse_is_the_largest_force_step_within_a_tenth_of_a_second_of_an_onset():
    n = 100
    contact = np.zeros(n, bool)
    contact[20:40] = True                    # onset at tick 20, lost at 40
    contact[60:] = True                      # onset at 60
    f = np.zeros(n)
    f[20:40] = np.linspace(1.0, 3.0, 20)     # a 1 N step at the onset, then ~0.1 N per tick
    f[60:] = 0.5
    f[75] = 3.0                              # 15 ticks after the onset: outside its 10-tick window
    m = metrics.compute(contact_run(n, contact, f))
    assert m["peak_impulse_N"] == pytest.approx(1.0) and m["contact_onsets"] == 2
    assert m["contact_fraction"] == pytest.approx(60 / 100)


def test_in_permanent_contact_the_peak_impulse_is_over_the_settled_run():
    n = 1000                                 # 10 s; settle_s = 5 s
    f = np.zeros(n)
    f[100] = 4.0                             # start-up: not counted
    f[700] = 0.3
    m = metrics.compute(contact_run(n, np.ones(n, bool), f))
    assert m["peak_impulse_N"] == pytest.approx(0.3) and m["contact_onsets"] == 0
    assert m["contact_fraction"] == 1.0


def test_drift_is_the_mean_position_gap_over_the_last_second():
    n = 300
    x_m = np.linspace(0.0, 0.3, n)
    x_s = x_m.copy()
    x_s[-100:] -= np.linspace(0.0, 0.02, 100)        # the last second drifts to 2 cm behind
    m = metrics.compute(contact_run(n, np.ones(n, bool), np.zeros(n), x_m=x_m, x_s=x_s))
    assert m["drift_m"] == pytest.approx(0.01, rel=1e-12)


def test_theta_error_is_against_the_true_model_and_none_where_there_is_none():
    from tdpc_net.identification import true_theta
    n = 50
    r = contact_run(n, np.ones(n, bool), np.zeros(n))
    theta = true_theta(mass_kg=0.5, Kp=30.0, Ki=300.0, K=5.0, B=0.5, dt_s=0.01)
    for name, value in zip(("th_b1", "th_b2", "th_b3", "th_g1", "th_g2", "th_g3"), theta):
        r.master[name] = np.full(n, value)
    assert metrics.compute(r)["theta_rel_error"] == 0.0
    r.master["th_g1"] = np.full(n, 2 * theta[3])
    assert metrics.compute(r)["theta_rel_error"] == pytest.approx(abs(theta[3]) / np.linalg.norm(theta))
    r.slave["K_env_Npm"][-1] = 50.0                  # the model in force at the end is the one
    stiff = true_theta(mass_kg=0.5, Kp=30.0, Ki=300.0, K=50.0, B=0.5, dt_s=0.01)
    got = [r.master[k][-1] for k in ("th_b1", "th_b2", "th_b3", "th_g1", "th_g2", "th_g3")]
    assert metrics.compute(r)["theta_rel_error"] == pytest.approx(
        np.linalg.norm(np.subtract(got, stiff)) / np.linalg.norm(stiff))
    assert metrics.compute(contact_run(n, np.ones(n, bool), np.zeros(n), controller="tdpn"))["theta_rel_error"] is None
    walled = contact_run(n, np.ones(n, bool), np.zeros(n))
    walled.scenario = walled.scenario.with_overrides({"environment.model": "wall"})
    assert metrics.compute(walled)["theta_rel_error"] is None
