import numpy as np
import pytest

from tdpc_net.controllers import registry
from tdpc_net.messages import BackwardPacket
from tdpc_net.master import MasterCore
from tdpc_net.scenario import Scenario
from tdpc_net.simulator import simulate

#: the scenario with the paper's controller (Fig. 6), which these tests were written for
PAPER = Scenario().with_overrides({"controller.name": "ptdpc-deriv"})


def bp(n, f=0.1, v_prev=0.0, E_s=0.0):
    return BackwardPacket(n, f, 0.0, n - 1, v_prev, E_s, 0.0)


def test_zero_delay_prediction_is_the_measurement_and_W_stays_zero():
    sc = PAPER.with_overrides({"delay.tf_s": 0.0, "delay.tb_s": 0.0})
    m = MasterCore(sc, control=registry.master(sc))
    v_prev = 0.0
    for n in range(5):
        pkt, rec = m.step(n, [bp(n, f=0.1 * n, v_prev=v_prev)])
        assert rec.horizon == 0 and rec.f_hat_N == rec.f_md_N == 0.1 * n
        assert rec.W_J == 0.0 and rec.W_plus_J == 0.0 and rec.case == 0
        v_prev = rec.v_sd_mps


def test_horizon_follows_the_newest_measured_slot():
    m = MasterCore(PAPER, control=registry.master(PAPER))
    assert m.step(0)[1].horizon == 1       # nothing yet: slot −1, the plant at rest
    for n in range(1, 30):
        m.step(n)
    _, rec = m.step(30, [bp(3, f=0.3), bp(5, f=0.5), bp(4, f=0.4)])   # out of order: sorted, newest wins
    assert rec.horizon == 25 and rec.f_md_N == 0.5
    assert m.n_stale == 0
    m.ingest(bp(4))
    assert m.n_stale == 1


def test_estimator_skips_regressors_with_a_lost_slot():
    m = MasterCore(PAPER, control=registry.master(PAPER))
    for n in range(20):
        m.step(n)
    for j in range(5):
        m.ingest(bp(j))
    assert m.control.kf.n_updates == 5
    m.ingest(bp(7))      # slot 6 lost: ψ(7) would hold a guess, not a measurement
    m.ingest(bp(8))      # ψ(8) needs slots 5, 6, 7: still incomplete
    m.ingest(bp(9))
    assert m.control.kf.n_updates == 5
    m.ingest(bp(10))     # 7, 8, 9 measured again
    assert m.control.kf.n_updates == 6


def test_W_true_uses_the_slave_energy_it_reports():
    m = MasterCore(PAPER, control=registry.master(PAPER))
    for n in range(10):
        m.step(n)
    m.ingest(bp(5, E_s=0.25))
    assert m.W_true_n == 4
    assert m.W_true_J == pytest.approx(m._E_m_ring[4] - 0.25)


@pytest.mark.parametrize("controller", ["tdpa", "ptdpc", "ptdpc-deriv"])
def test_corrections_are_charged_once_as_applied(controller):
    sc = PAPER.with_overrides({"controller.name": controller})
    M = simulate(sc).master
    dt = sc.timing.dt_s
    W_prev = np.concatenate([[0.0], M["W_plus_J"][:-1]])
    # W(n) = W⁺(n−1) + ΔT(P_m + P_s), with P_s taken before the correction
    np.testing.assert_allclose(M["W_J"], W_prev + dt * (M["P_m_W"] + M["P_s_W"]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(M["P_s_W"], -M["f_hat_N"] * M["v_m_mps"], rtol=0, atol=0)
    # W⁺ = W + ΔT(f_PC v_m + v_PC f̂): what was applied after filter and caps
    applied = dt * (M["f_pc_N"] * M["v_m_mps"] + M["v_pc_mps"] * M["f_hat_N"])
    np.testing.assert_allclose(M["W_plus_J"], M["W_J"] + applied, rtol=0, atol=1e-15)
    assert np.all(applied >= 0.0)
    assert np.all(M["alpha_m"] >= 0) and np.all(M["alpha_s"] >= 0)
    assert np.max(np.abs(M["v_pc_mps"])) <= sc.controller.v_pc_max_mps
    assert np.max(np.abs(M["f_pc_N"])) <= sc.controller.f_pc_max_N
    np.testing.assert_allclose(M["f_pc_N"], M["alpha_m"] * M["v_m_mps"], atol=1e-12)
    np.testing.assert_allclose(M["v_pc_mps"], M["alpha_s"] * M["f_hat_N"], atol=1e-12)
    np.testing.assert_array_equal(M["f_m_N"], M["f_md_N"] + M["f_pc_N"])
    np.testing.assert_array_equal(M["v_sd_mps"], M["v_m_mps"] - M["v_pc_mps"])
    assert np.all(np.abs(M["f_hat_N"]) <= sc.predictor.f_max_N)


def test_observe_only_controller_never_acts():
    M = simulate(PAPER.with_overrides({"controller.name": "none"})).master
    assert not np.any(M["f_pc_N"]) and not np.any(M["v_pc_mps"])
    assert np.all(M["case"] <= 0)


def test_a_skipped_tick_books_the_held_commands_and_no_correction():
    sc = PAPER
    m = MasterCore(sc, control=registry.master(sc))
    for n in range(60):
        m.step(n, [bp(n - 50, f=0.2, v_prev=0.05)] if n >= 50 else [])
    _, last = m.step(60, [bp(10, f=0.2, v_prev=0.05)])
    W_before = m.control.observer.W_plus_J
    rec = m.skip(61)
    assert rec.skipped and rec.case == 0 and rec.f_pc_N == 0.0 and rec.v_pc_mps == 0.0
    assert rec.f_m_N == last.f_m_N and rec.v_sd_mps == last.v_sd_mps and rec.f_hat_N == last.f_hat_N
    dt = sc.timing.dt_s
    assert rec.W_plus_J == rec.W_J == pytest.approx(
        W_before + dt * (last.f_m_N * rec.v_m_mps - last.f_hat_N * last.v_sd_mps))
    assert m.control.v_hist[61] == last.v_sd_mps and m.n_skipped == 1
    _, after = m.step(62)
    assert not after.skipped and after.n == 62


def test_a_held_slot_is_rebooked_with_what_the_slave_applied():
    sc = PAPER
    m = MasterCore(sc, control=registry.master(sc))
    recs = [m.step(n)[1] for n in range(10)]
    W_before = m.control.observer.W_plus_J
    # slot 4 reported applied with another command than the one booked (a held value)
    m.ingest(bp(5, f=0.2, v_prev=recs[4].v_sd_mps + 0.1))
    assert m.n_rebooked == 1
    assert m.control.v_hist[4] == pytest.approx(recs[4].v_sd_mps + 0.1)
    assert m.control.observer.W_plus_J == pytest.approx(W_before - sc.timing.dt_s * recs[4].f_hat_N * 0.1)
    m.ingest(bp(6, f=0.2, v_prev=recs[5].v_sd_mps))     # applied as booked: nothing to do
    assert m.n_rebooked == 1


def test_a_packet_older_than_the_history_is_dropped_and_counted():
    sc = PAPER.with_overrides({"predictor.history_ticks": 64})
    m = MasterCore(sc, control=registry.master(sc))
    for n in range(200):
        m.step(n)
    m.step(200, [bp(100)])
    assert m.n_too_old == 1 and m.newest_n == -1


def test_forward_loss_is_held_at_the_slave_and_rebooked_at_the_master():
    class DropEveryTenth:
        def __init__(self):
            self.k = 0

        def sample(self, stamp_ns):
            self.k += 1
            return () if self.k % 10 == 0 else ((200_000_000, 0),)

    result = simulate(PAPER, forward=DropEveryTenth())
    c = result.counts
    assert c["fwd_dropped"] == 200 and c["slave_missed"] == 198       # 2 were still in flight
    # every held slot whose report came back within the run was rebooked
    S, M = result.slave, result.master
    newest = M["W_true_n"][-1] + 1
    reported_missed = int(np.sum(S["missed"] & (S["n"] + 1 <= newest)))
    assert reported_missed > 150 and c["master_rebooked"] == reported_missed
    from tdpc_net import metrics
    slots, W_true = metrics.network_energy(result)
    M = result.master
    ok = M["W_true_n"] >= 0
    np.testing.assert_allclose(M["W_true_J"][ok], W_true[M["W_true_n"][ok]], rtol=1e-9, atol=1e-12)


def test_a_backward_packet_from_the_future_cannot_blind_the_master():
    m = MasterCore(PAPER, control=registry.master(PAPER))
    for n in range(20):
        m.step(n)
    m.ingest(bp(10**9))                   # forged: a slot far beyond the current tick
    assert m.n_from_future == 1 and m.newest_n == -1
    _, rec = m.step(20, [bp(3, f=0.3)])
    assert m.newest_n == 3 and rec.f_md_N == 0.3 and m.n_stale == 0


def test_the_safe_state_displays_no_force_sends_nothing_and_books_no_energy():
    m = MasterCore(PAPER, control=registry.master(PAPER))
    for n in range(200):                               # the operator moves, corrections act
        m.step(n, [bp(n - 50, f=0.5, v_prev=0.01)] if n >= 50 else [])
    W_plus, E_m = m.control.observer.W_plus_J, m.E_m_J
    recs = [m.safe(n) for n in range(200, 260)]
    assert all(r.safe and not r.skipped and r.f_m_N == 0.0 and r.f_pc_N == 0.0 and r.v_sd_mps == 0.0
               for r in recs)
    assert all(r.W_plus_J == W_plus for r in recs) and m.E_m_J == E_m and m.n_safe == 60
    assert any(r.v_m_mps != 0.0 for r in recs)         # the operator still moves the device
    _, rec = m.step(260)                               # back: a normal tick again
    assert not rec.safe


def test_a_restarted_slave_continues_the_energy_account():
    m = MasterCore(PAPER, control=registry.master(PAPER))
    for n in range(10):
        m.step(n)
    m.ingest(bp(5, E_s=0.25))
    m.slave_restarted()                                # the new process reports E_s from 0 again
    m.ingest(bp(8, E_s=0.0))
    assert m.n_slave_restarts == 1
    assert m.W_true_J == pytest.approx(m._E_m_ring[7] - 0.25)
    m.ingest(bp(9, E_s=0.125))
    assert m.W_true_J == pytest.approx(m._E_m_ring[8] - 0.375)
