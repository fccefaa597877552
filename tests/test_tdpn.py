"""The Time Delay Power Network: one port's energies in closed form, and the whole
scheme's observers on every shipped delay profile."""

from functools import lru_cache

import numpy as np
import pytest

from tdpc_net.controllers import registry
from tdpc_net import metrics, profiles
from tdpc_net.master import MasterCore
from tdpc_net.messages import BackwardPacket
from tdpc_net.scenario import Scenario
from tdpc_net.simulator import simulate
from tdpc_net.port_energy import TdpnPort


def test_port_splits_its_power_into_monotone_input_and_output_energies():
    port = TdpnPort(0.01)
    for P in (2.0, -1.0, 0.0, 3.0, -0.5):
        port.book(P, 0.0)
    assert port.E_in_J == pytest.approx(0.05)          # ΔT·(2 + 3)
    assert port.E_out_J == pytest.approx(0.015)        # ΔT·(1 + 0.5)


def test_observer_is_remote_input_less_own_output_and_holds_the_largest_remote_value():
    port = TdpnPort(0.01)
    port.receive(0.02)
    assert port.observe(-1.0) == pytest.approx(0.01)   # 0.02 − ΔT·1
    assert port.observe(+5.0) == pytest.approx(0.02)   # an input costs no budget
    port.receive(0.01)                                  # an older, smaller value (reordered): ignored
    assert port.E_in_remote_J == 0.02
    assert port.book(-3.0, 0.0) == pytest.approx(-0.01)
    assert port.book(0.0, 0.004) == pytest.approx(-0.01) and port.E_diss_J == 0.004


def tdpn(**overrides):
    return Scenario().with_overrides({"controller.name": "tdpn", **overrides})


def test_master_port_dissipates_exactly_the_output_beyond_the_slave_input_energy():
    sc = tdpn(**{"controller.port_energy": "sampled"})       # the ledger books the tick at once
    core = MasterCore(sc, control=registry.master(sc))
    dt = sc.timing.dt_s
    core.plant.v_m = 0.2                                  # the operator pushes the device
    core.ingest(BackwardPacket(0, -1.5, 0.0, -1, 0.0, 0.0, 0.0, 1e-3, 0.0))   # f_s = −1.5 N, E_in,s = 1 mJ
    pkt, rec = core.step(1)
    # uncorrected output ΔT·|f_md·v_m| = 0.01·0.3 = 3 mJ > 1 mJ: α_m takes the 2 mJ difference
    assert rec.case == 1 and rec.W_J == pytest.approx(1e-3 - dt * 1.5 * 0.2)
    assert rec.W_plus_J == pytest.approx(0.0, abs=1e-15)
    assert rec.f_pc_N == pytest.approx(1.0) and rec.alpha_m == pytest.approx(5.0)   # 2 mJ/(ΔT·v_m²)·v_m
    assert rec.E_out_m_J == pytest.approx(1e-3) and rec.E_in_s_rx_J == 1e-3
    assert pkt.v_pc_mps == 0.0 and pkt.E_in_J == 0.0      # the slave corrects itself


@lru_cache(maxsize=None)
def run(profile: str, dt: float = 0.01):
    r = simulate(tdpn(**{"timing.dt_s": dt}), profile=profiles.load(profile))
    return r, metrics.compute(r)


def settle_error_J(r) -> tuple[float, float]:
    """(master, slave): the largest gap between a tick's exact energy and the sampled estimate
    its W⁺ counted it with until it settled (the exact ledgers, docs/design.md §3.14).

    A guard that corrected a tick on its estimate leaves at most that gap as a debt,
    which the next outputs repay; a tick it cancelled whole exchanged nothing.
    """
    dt, M, S = r.scenario.timing.dt_s, r.master, r.slave
    exact_m = M["f_m_N"][:-1] * np.diff(M["x_m_m"])          # the held force over the device's travel
    exact_s = np.diff(S["E_s_cont_J"])                         # v_sd·∫ f_s dt, the plant's own
    return (float(np.max(np.abs(exact_m - dt * M["f_m_N"][:-1] * M["v_m_mps"][:-1]))),
            float(np.max(np.abs(exact_s - dt * S["f_s_N"][:-1] * S["v_sd_mps"][:-1]))))


def guard_debt_J(r) -> tuple[float, float]:
    """(master, slave): the most energy the guards can have let out uncorrected.

    A guard vetoes the division where v_m² < eps_v2 (master) or f_s² < eps_f2
    (slave); such a tick's uncorrected output is below ΔT·√eps·|f_md| or
    ΔT·√eps·|v_m|, and the debt is carried, so the sum over those ticks bounds it.
    """
    c, dt, M, S = r.scenario.controller, r.scenario.timing.dt_s, r.master, r.slave
    at_m = M["v_m_mps"] ** 2 < c.eps_v2
    at_s = S["f_s_N"] ** 2 < c.eps_f2
    return (dt * np.sqrt(c.eps_v2) * np.abs(M["f_md_N"][at_m]).sum(),
            dt * np.sqrt(c.eps_f2) * np.abs(S["v_m_mps"][at_s]).sum())


@pytest.mark.parametrize("profile", profiles.shipped())
def test_both_observers_stay_non_negative_on_every_shipped_profile(profile):
    r, m = run(profile)
    debt_m, debt_s = guard_debt_J(r)
    err_m, err_s = settle_error_J(r)
    assert debt_m + debt_s < 1e-3 and err_m + err_s < 1e-4   # small against the run's ~0.1 J
    assert r.master["W_plus_J"].min() >= -debt_m - err_m - 1e-15
    assert r.slave["W_slave_J"].min() >= -debt_s - err_s - 1e-15
    # the ledgers are exact, so the physical energy of the network is held where they are
    assert m["min_E_cont_J"] >= -(debt_m + debt_s + err_m + err_s) - 1e-15
    assert m["passive"] and m["stable"]
    # the slave's correction did work, and what it dissipated is booked
    assert m["pc_activations"] > 0 and r.slave["E_diss_s_J"][-1] > 0.0


def test_loss_holds_the_last_input_energy_received():
    """Each side budgets with exactly the value of the newest packet it got: lost ones cost nothing."""
    r, _ = run("lossy")
    M, S = r.master, r.slave
    assert r.counts["fwd_dropped"] > 0 and r.counts["bwd_dropped"] > 0
    # master: backward packet j carries the slave's E_in through slot j − 1 = W_true_n
    j1 = M["W_true_n"]
    seen = j1 >= 0
    slave_in = dict(zip(S["n"].tolist(), S["E_in_s_J"].tolist()))
    np.testing.assert_array_equal(M["E_in_s_rx_J"][seen], [slave_in[j] for j in j1[seen].tolist()])
    assert np.sum(np.diff(j1) == 0) > 20                  # ticks whose newest packet was an older one: held
    # slave: the budget of the packet it applied; a missed slot holds the previous packet's
    applied = S["applied_n"]
    np.testing.assert_array_equal(S["E_in_m_rx_J"][applied >= 0], M["E_in_m_J"][applied[applied >= 0]])
    assert S["missed"].sum() > 0


def test_a_correction_cancels_at_most_the_output_it_corrects():
    """Never damping a port into an input: a carried debt is not repaid by braking."""
    for profile in ("paper", "lossy", "jitter"):
        r, _ = run(profile)
        M, S = r.master, r.slave
        at_m, at_s = M["case"] == 1, S["v_pc_slave_mps"] != 0.0
        assert at_m.sum() > 0 and at_s.sum() > 0
        assert np.all(M["f_m_N"][at_m] * M["v_m_mps"][at_m] <= 1e-15)      # still an output, or none
        assert np.all(S["f_s_N"][at_s] * S["v_sd_mps"][at_s] >= -1e-15)    # (slave: −f_s v_sd ≤ 0)
        # and the recorded W⁺ is the port's own account: its settled ledger, and the tick's own
        # output at its sampled estimate until it settles
        dt = r.scenario.timing.dt_s
        np.testing.assert_allclose(M["W_plus_J"], M["E_in_s_rx_J"] - M["E_out_m_J"]
                                   + np.minimum(dt * M["f_m_N"] * M["v_m_mps"], 0.0), atol=1e-15)
        np.testing.assert_allclose(S["W_slave_J"], S["E_in_m_rx_J"] - S["E_out_s_J"]
                                   + np.minimum(-dt * S["f_s_N"] * S["v_sd_mps"], 0.0), atol=1e-15)


def test_the_paper_profile_at_1_ms():
    r, m = run("paper", 0.001)
    debt_m, debt_s = guard_debt_J(r)
    err_m, err_s = settle_error_J(r)
    assert r.master["W_plus_J"].min() >= -debt_m - err_m - 1e-15
    assert r.slave["W_slave_J"].min() >= -debt_s - err_s - 1e-15
    assert m["min_E_cont_J"] >= -(debt_m + debt_s + err_m + err_s) - 1e-15 and m["stable"]


def test_a_restarted_slave_is_budgeted_with_what_the_old_one_left():
    core = MasterCore(tdpn(), control=registry.master(tdpn()))
    for n in range(4):
        core.step(n)
    core.port.E_in_J = 0.05                            # the master has put 50 mJ in, say
    # the old slave: E_in,s = 4 mJ, E_out,s = 30 mJ
    core.ingest(BackwardPacket(2, 0.5, 0.0, 1, 0.1, 0.026, 0.0, 0.004, 0.0, 0.030))
    core.slave_restarted()
    core.ingest(BackwardPacket(3, 0.5, 0.0, -1, 0.0, 0.0, 0.0, 0.001, 0.0))   # the new one counts from 0
    assert core.port.E_in_remote_J == pytest.approx(0.005)                      # 4 + 1 mJ
    assert core._budget_J() == pytest.approx(0.05 - 0.030)
    pkt, _ = core.step(4)
    assert pkt.E_in_J == pytest.approx(core.port.E_in_J - 0.030)


def test_while_the_slave_is_gone_the_budget_is_the_one_a_new_process_would_need():
    core = MasterCore(tdpn(), control=registry.master(tdpn()))
    for n in range(4):
        core.step(n)
    core.port.E_in_J = 0.05
    core.ingest(BackwardPacket(2, 0.5, 0.0, 1, 0.1, 0.026, 0.0, 0.004, 0.0, 0.030))   # took 30 mJ out
    assert core._budget_J() == pytest.approx(0.05)        # its own budget: everything the master put in
    core.slave_lost()
    assert core._budget_J() == pytest.approx(0.02)        # a new process may take over: less the 30 mJ
    core.ingest(BackwardPacket(3, 0.5, 0.0, 2, 0.1, 0.030, 0.0, 0.004, 0.0, 0.034))   # a report still in flight
    assert core._budget_J() == pytest.approx(0.016)       # followed as it arrives
    core.slave_back()                                     # it was the same process, frozen
    assert core._budget_J() == pytest.approx(0.05)


def test_the_old_process_s_last_packets_in_the_restart_batch_count_for_the_old_process():
    core = MasterCore(tdpn(), control=registry.master(tdpn()))
    for n in range(4):
        core.step(n)
    core.port.E_in_J = 0.05
    old = BackwardPacket(2, 0.5, 0.0, 1, 0.1, 0.026, 0.0, 0.004, 0.0, 0.030)   # took 30 mJ out, put 4 in
    new = BackwardPacket(3, 0.5, 0.0, -1, 0.0, 0.0, 0.0, 0.001, 0.0)     # the new process: 1 mJ in
    pkt, rec = core.step(4, [old, new], restart_at=1)                     # the order they arrived in
    assert rec.E_in_s_rx_J == pytest.approx(0.005) and core.n_slave_restarts == 1
    assert pkt.E_in_J == pytest.approx(core.port.E_in_J - 0.030)
