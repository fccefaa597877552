"""``ptdpc-anchored``: the observer re-anchored in closed form, the TDPN split's bound on the
measured energy, the loop guard, on a representative part of the matrix of docs/comparison.md."""

from functools import lru_cache

import numpy as np
import pytest

from tdpc_net.controllers import registry
from tdpc_net import metrics, profiles
from tdpc_net.delay import DelayLine
from tdpc_net.master import MasterCore
from tdpc_net.scenario import Scenario
from tdpc_net.simulator import simulate
from tdpc_net.slave import SlaveCore


@lru_cache(maxsize=None)
def run(profile: str | None = "paper", dt: float = 0.01, K: float = 5.0, tf: float = 0.2, tb: float = 0.3,
        duration: float = 20.0):
    sc = Scenario().with_overrides({"timing.dt_s": dt, "timing.duration_s": duration, "environment.K": K,
                                    "delay.tf_s": tf, "delay.tb_s": tb})
    assert sc.controller.name == "ptdpc-anchored"
    r = simulate(sc, profile=profiles.load(profile) if profile else None)
    return r, metrics.compute(r)


def test_the_observer_counts_every_reported_slot_as_measured_and_the_rest_as_predicted():
    """W⁺(n) = W_true(j−1) + E_m(n) − E_m(j−1) − ΔT·Σ_{j≤i≤n} f̂_s(i)·v̂_sd(i), j the newest reported slot
    and v̂_sd the command the slave is expected to apply (its guard included); the cores stepped directly."""
    prof = profiles.load("jitter")
    sc = Scenario().with_overrides({"timing.duration_s": 6.0})
    master, slave = MasterCore(sc, control=registry.master(sc)), SlaveCore(sc, profiles.playout_ticks(prof, sc.dt_ns), control=registry.slave(sc))
    fwd, bwd = DelayLine(prof.sampler("forward")), DelayLine(prof.sampler("backward"))
    recs, expected_v_sd = [], []
    for m in range(sc.n_ticks):
        back = slave.measure(m)
        if back is not None:
            bwd.send(back, m * sc.dt_ns)
        pkt, rec = master.step(m, bwd.deliver(m * sc.dt_ns))
        recs.append(rec)
        expected_v_sd.append(master.control.expected_v_sd_mps)
        fwd.send(pkt, m * sc.dt_ns)
        slave.actuate(m, fwd.deliver(m * sc.dt_ns))
    dt = sc.timing.dt_s
    W_plus, W_true = np.array([r.W_plus_J for r in recs]), np.array([r.W_true_J for r in recs])
    E_m, j = np.array([r.E_m_J for r in recs]), np.array([r.W_true_n for r in recs]) + 1
    S_hat = np.cumsum(dt * np.array([r.f_hat_N for r in recs]) * np.array(expected_v_sd))
    n = np.arange(len(recs))
    reported = j >= 1
    expected = (W_true + E_m - np.where(reported, E_m[j - 1], 0.0) - (S_hat - np.where(reported, S_hat[j - 1], 0.0)))
    assert np.all(j <= n) and (n - j).max() > 40                  # slots were in flight
    assert np.any(np.array(expected_v_sd) != np.array([r.v_sd_mps for r in recs]))   # the guard was foreseen
    np.testing.assert_allclose(W_plus, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("profile, dt, K, tf, tb", [
    ("paper", 0.01, 5.0, 0.2, 0.3),
    ("paper", 0.001, 5.0, 0.2, 0.3),
    ("jitter", 0.01, 50.0, 0.2, 0.3),
    ("lossy", 0.01, 100.0, 0.2, 0.3),
    ("time-varying", 0.001, 20.0, 0.2, 0.3),
    (None, 0.01, 100.0, 1.0, 1.0),
])
def test_stable_and_passive_on_the_measured_energy(profile, dt, K, tf, tb):
    r, m = run(profile, dt, K, tf, tb, duration=20.0 if dt == 0.01 else 10.0)
    assert m["stable"] and m["passive"]
    assert m["min_W_true_J"] >= -1e-3
    # the TDPN split: each port's W⁺ is its own account, never below what a guard declined
    M, S = r.master, r.slave
    assert S["W_slave_J"].min() >= -1e-3 and np.all(np.isfinite(M["W_plus_J"]))


@pytest.mark.parametrize("profile", [None, "paper"])
def test_the_paper_scenario_at_10_ms_against_the_paper_s_controller(profile):
    """Constant 0.2/0.3 s delays, and the same through the relay's sampler (the `paper` profile, D one tick more)."""
    _, a = run(profile)
    sc = Scenario().with_overrides({"controller.name": "ptdpc-deriv"})
    p = metrics.compute(simulate(sc, profile=profiles.load(profile) if profile else None))
    assert a["rms_track_mps"] < p["rms_track_mps"] and a["chatter_mps"] < p["chatter_mps"] / 2
    assert a["passive"] and not p["passive"] and not p["passive_E_cont"]
    # the force: more faithful on constant delays; through the sampler the master's guard, which
    # counts the device's held force exactly, cancels outputs the paper's controller displays — the
    # price of the physical energy (docs/design.md §3.14: 0.0140 against 0.0097 N)
    if profile is None:
        assert a["rms_force_transparency_N"] < p["rms_force_transparency_N"]
    else:
        assert p["min_E_cont_J"] < 20 * p["passive_bound_J"] < a["passive_bound_J"] <= a["min_E_cont_J"]


def test_each_guard_cancels_at_most_its_port_s_output():
    r, _ = run("lossy", K=100.0)
    S = r.slave
    at_s = S["v_pc_slave_mps"] != 0.0
    assert at_s.sum() > 0
    assert np.all(S["f_s_N"][at_s] * S["v_sd_mps"][at_s] >= -1e-15)       # still an output, or none
    # K = 100 at 10 ms is counted exactly (docs/design.md §3.14): W⁺ holds the tick's output as sampled
    held_out = 0.01 * np.maximum(S["f_s_N"] * S["v_sd_mps"], 0.0)
    np.testing.assert_allclose(S["W_slave_J"], S["E_in_m_rx_J"] - S["E_out_s_J"] - held_out, atol=1e-15)


def test_the_loop_guard_keeps_the_inner_loop_gain_at_most_a_quarter():
    r, _ = run(K=50.0)
    M = r.master
    acting = M["alpha_s"] > 0.0
    assert acting.sum() > 100
    gain = M["alpha_s"][acting] * np.abs(M["th_g1"][acting])
    assert gain.max() <= 0.25 * (1 + 1e-12)
    assert (M["alpha_s_req"][acting] * np.abs(M["th_g1"][acting])).max() > 0.25    # and it had work to do


def test_alpha_s_filtered_at_3_hz_keeps_a_long_delay_stiff_contact_from_growing(tmp_path):
    """Constant 1/1 s through the relay's sampler, K = 50, 10 ms: the paper's 10 Hz filter drives the
    device further beyond the operator's command than 3 Hz (docs/design.md §3.13).  With sampled
    ledgers the 20 s run grew past the verdict (1.56); counted exactly it stays below (1.30)."""
    path = tmp_path / "const-1-1.toml"
    path.write_text("[forward]\ndelay_ms = 1000\n[backward]\ndelay_ms = 1000\n", encoding="utf-8")
    prof = profiles.load(str(path))
    sc = Scenario().with_overrides({"environment.K": 50.0})
    assert sc.alpha_s_cutoff_hz == 3.0
    ours = metrics.compute(simulate(sc, profile=prof))
    paper_filter = metrics.compute(simulate(sc.with_overrides({"table1.alpha_s_cutoff_hz": 10.0}), profile=prof))
    assert ours["stable"] and ours["passive"] and paper_filter["passive"]
    assert ours["v_growth_last_vs_second_quarter"] < paper_filter["v_growth_last_vs_second_quarter"]
    assert ours["rms_track_mps"] < paper_filter["rms_track_mps"]
    assert Scenario().with_overrides({"controller.name": "ptdpc-deriv"}).alpha_s_cutoff_hz == 10.0
