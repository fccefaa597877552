"""How the TDPN ledgers count a port's energy: Colgate's condition in closed form, the exact
ledger equal to the plants' continuous energies, and the cells the samples mislead on."""

import numpy as np
import pytest

from tdpc_net import metrics, profiles
from tdpc_net.port_energy import counts_exactly, sampled_hold_passive
from tdpc_net.scenario import Scenario, ScenarioError
from tdpc_net.simulator import simulate
from tdpc_net.port_energy import TdpnPort


@pytest.mark.parametrize("K, dt, passive", [
    (5.0, 0.01, True),      # 0.6 > 0.025 + 0.5: the paper scenario
    (20.0, 0.01, False),    # 0.6 > 0.1 + 0.5 fails at equality
    (100.0, 0.01, False),   # 0.6 < 0.5 + 0.5
    (100.0, 0.001, True),   # 0.6 > 0.05 + 0.5
])
def test_colgate_s_condition_b_above_K_dt_over_2_plus_B(K, dt, passive):
    assert sampled_hold_passive(b_Nspm=0.6, K=K, B=0.5, dt_s=dt) is passive
    assert counts_exactly("derived", b_Nspm=0.6, K=K, B=0.5, dt_s=dt) is not passive
    assert counts_exactly("exact", b_Nspm=0.6, K=K, B=0.5, dt_s=dt)
    assert not counts_exactly("sampled", b_Nspm=0.6, K=K, B=0.5, dt_s=dt)


def test_the_scenario_option_is_checked_and_each_controller_has_its_default():
    with pytest.raises(ScenarioError, match=r"controller\.port_energy: unknown 'zoh'"):
        Scenario().with_overrides({"controller.port_energy": "zoh"})
    stiff = Scenario().with_overrides({"environment.K": 100.0})
    assert Scenario().exact_port_energy and stiff.exact_port_energy        # ptdpc-anchored: exact
    assert Scenario().with_overrides({"controller.name": "tdpn"}).exact_port_energy      # the TDPN: exact
    assert not Scenario().with_overrides({"controller.name": "ptdpc-deriv"}).exact_port_energy   # the paper's
    assert not Scenario().with_overrides({"controller.port_energy": "derived"}).exact_port_energy   # K = 5
    assert stiff.with_overrides({"controller.port_energy": "derived"}).exact_port_energy
    assert not stiff.with_overrides({"controller.port_energy": "sampled"}).exact_port_energy


def test_an_exact_ledger_books_a_tick_when_it_is_settled_and_estimates_it_until_then():
    port = TdpnPort(0.01, exact=True)
    port.receive(0.05)
    assert port.book(-2.0, 0.001) == pytest.approx(0.05 - 0.02)   # the held tick's sampled output, estimated
    assert port.E_out_J == 0.0 and port.E_diss_J == 0.001
    port.settle(-0.03)                                              # what it really took out
    assert port.E_out_J == 0.03 and port.observe(0.0) == pytest.approx(0.02)
    port.book(4.0, 0.0)
    port.settle(0.039)
    assert port.E_in_J == 0.039 and port.E_out_J == 0.03


@pytest.fixture(scope="module")
def exact_run():
    sc = Scenario().with_overrides({"environment.K": 100.0, "controller.port_energy": "exact"})
    return simulate(sc, profile=profiles.load("jitter"))


def test_the_master_s_exact_ledger_is_the_device_s_continuous_energy(exact_run):
    """f_m(n)·(x_m(n+1) − x_m(n)) summed is the plant's ∫ f_m v_m dt, recorded at the start of each tick."""
    M = exact_run.master
    net = M["E_in_m_J"] - M["E_out_m_J"]              # through tick n−1, recorded at tick n
    np.testing.assert_allclose(net, M["E_m_cont_J"], rtol=0, atol=1e-12)
    sampled = np.cumsum(0.01 * M["f_m_N"] * M["v_m_mps"])
    assert np.abs(sampled[:-1] - M["E_m_cont_J"][1:]).max() > 1e-3   # the samples miss what the hold does


def test_the_slave_s_exact_ledger_is_the_arm_s_continuous_energy(exact_run):
    """v_sd(n)·∫ f_s dt over the tick, the drive's integral of its force sensor: ∫ f_s v_sd dt."""
    S = exact_run.slave
    net = -(S["E_in_s_J"] - S["E_out_s_J"])            # out of the network, through tick m−1
    np.testing.assert_allclose(net, S["E_s_cont_J"], rtol=0, atol=1e-12)   # ∫ f_s v_sd dt through tick m−1
    sampled = np.r_[0.0, S["E_s_J"][:-1]]              # ΔT·Σ f_s·v_sd through tick m−1
    assert np.abs(sampled - S["E_s_cont_J"]).max() > 0.01


def test_a_sensor_read_once_a_tick_counts_the_trapezoid_of_its_samples():
    """With noise or a quantum the force is known at the ticks only: the slave's ledger is their trapezoid."""
    sc = Scenario().with_overrides({"sensor.force_quantum_N": 1e-6, "timing.duration_s": 5.0})
    S = simulate(sc, profile=profiles.load("paper")).slave
    f, v = S["f_s_N"], S["v_sd_mps"]
    trapezoid = np.r_[0.0, np.cumsum(0.01 * v[:-1] * 0.5 * (f[:-1] + f[1:]))]     # through tick m−1
    np.testing.assert_allclose(-(S["E_in_s_J"] - S["E_out_s_J"]), trapezoid, rtol=0, atol=1e-12)


@pytest.mark.parametrize("controller", ["ptdpc-anchored", "tdpn"])
def test_a_stiff_contact_without_delay_is_stable_counted_exactly_and_diverges_counted_on_samples(controller):
    """K = 100 N/m at 10 ms, no delay: Colgate's condition fails (docs/design.md §3.14)."""
    sc = Scenario().with_overrides({"environment.K": 100.0, "controller.name": controller})
    zero = profiles.load("zero")
    exact = metrics.compute(simulate(sc.with_overrides({"controller.port_energy": "exact"}), profile=zero))
    sampled = metrics.compute(simulate(sc.with_overrides({"controller.port_energy": "sampled"}), profile=zero))
    assert exact["stable"] and exact["passive"] and exact["final_E_cont_J"] >= -1e-3
    assert not sampled["stable"] and sampled["final_E_cont_J"] < -1.0


def test_derived_counts_the_paper_scenario_on_samples_bit_for_bit():
    """K = 5 at 10 ms meets Colgate's condition: ``derived`` is ``sampled`` there, to the last bit."""
    sc = Scenario()
    a = simulate(sc.with_overrides({"controller.port_energy": "derived"}), profile=profiles.load("paper"))
    b = simulate(sc.with_overrides({"controller.port_energy": "sampled"}), profile=profiles.load("paper"))
    for side in ("master", "slave"):
        for key, col in getattr(a, side).items():
            assert np.array_equal(col, getattr(b, side)[key], equal_nan=True), key


@pytest.mark.parametrize("controller", ["ptdpc-anchored", "tdpn"])
def test_where_the_samples_pass_colgate_s_condition_they_still_drift_and_the_exact_ledgers_do_not(controller):
    """K = 5 at 10 ms on `jitter`, 60 s: a sampled ledger reads W_true ≥ 0 while the network generates
    energy; counted exactly, the continuous energy stays above the bound (docs/design.md §3.14)."""
    sc = Scenario().with_overrides({"controller.name": controller, "timing.duration_s": 60.0})
    jitter = profiles.load("jitter")
    sampled = metrics.compute(simulate(sc.with_overrides({"controller.port_energy": "sampled"}), profile=jitter))
    exact = metrics.compute(simulate(sc, profile=jitter))
    assert sampled["passive_W_true"] and not sampled["passive_E_cont"] and sampled["energies_disagree"]
    assert exact["passive"] and exact["min_E_cont_J"] > -1e-4 and not exact["energies_disagree"]
