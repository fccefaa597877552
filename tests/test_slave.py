import pytest

from tdpc_net.controllers import registry
from tdpc_net.messages import ForwardPacket
from tdpc_net.scenario import Scenario
from tdpc_net.slave import SlaveCore

#: the scenario with the paper's controller (Fig. 6), which these tests were written for
PAPER = Scenario().with_overrides({"controller.name": "ptdpc-deriv"})


def core(D=2):
    sc = PAPER.with_overrides({"delay.tf_s": 0.01 * D, "delay.playout_ticks": D})
    return SlaveCore(sc, control=registry.slave(sc))


def test_playout_applies_packet_n_at_tick_n_plus_D():
    s = core(D=2)
    assert s.measure(0) is None and s.measure(1) is None   # before slot 0: at rest
    s.actuate(0, [ForwardPacket(0, 0.3, 0.1)])                # arrives early: buffered
    rec = s.actuate(1, [ForwardPacket(1, 0.5, 0.0)])
    assert rec.v_sd_mps == 0.0 and rec.applied_n == -1 and not rec.missed
    back = s.measure(2)
    assert back.n == 0 and back.prev_applied_n == -1 and back.prev_v_sd_mps == 0.0
    rec = s.actuate(2)
    assert (rec.n, rec.applied_n, rec.missed) == (0, 0, False)
    assert rec.v_sd_mps == pytest.approx(0.2)                # v_m − v_PC
    back = s.measure(3)
    assert (back.n, back.prev_applied_n, back.prev_v_sd_mps) == (1, 0, pytest.approx(0.2))
    assert back.f_s_N == pytest.approx(s.plant.f_s_N) and back.f_s_N > 0


def test_missing_packet_holds_the_previous_command_and_late_one_is_dropped():
    s = core(D=1)
    s.actuate(0, [ForwardPacket(0, 0.4, 0.0)])
    s.actuate(1)                                   # applies packet 0
    rec = s.actuate(2)                             # packet 1 missing: hold
    assert rec.missed and rec.applied_n == 0 and rec.v_sd_mps == pytest.approx(0.4)
    back = s.measure(3)
    assert back.prev_applied_n == 0 and back.prev_v_sd_mps == pytest.approx(0.4)
    s.actuate(3, [ForwardPacket(1, 9.0, 0.0), ForwardPacket(2, 0.1, 0.0), ForwardPacket(2, 0.1, 0.0)])
    assert (s.n_missed, s.n_late, s.n_duplicate) == (1, 1, 1)
    assert s.v_sd_mps == pytest.approx(0.1)


def test_energy_counters():
    s = core(D=0)
    dt = s.dt_s
    expected = 0.0
    for m in range(50):
        back = s.measure(m)
        assert back.E_s_J == pytest.approx(expected, abs=1e-15)   # through slot m − 1
        rec = s.actuate(m, [ForwardPacket(m, 0.2, 0.0)])
        expected += dt * rec.f_s_N * 0.2                           # ΔT·f_s(m)·v_sd(m)
        assert rec.E_s_J == pytest.approx(expected, abs=1e-15)
    # continuous-time port energy: v_sd·∫f_s dt, larger than the left-point sum
    # because f_s grows during each tick
    assert s.plant.E_s_cont_J > expected > 0


def test_the_logged_sample_is_the_one_sent_back():
    s = core(D=1)
    for m in range(30):
        back = s.measure(m)
        rec = s.actuate(m, [ForwardPacket(m, 0.1 * (m % 3), 0.0)])
        if back is not None:
            assert (rec.n, rec.f_s_N, rec.v_s_mps) == (back.n, back.f_s_N, back.v_s_mps)


def test_a_packet_from_the_future_is_counted_not_buffered():
    s = core(D=1)
    s.actuate(0, [ForwardPacket(10**6, 9.0, 0.0)])
    assert s.n_from_future == 1 and not s._buffer


def test_the_safe_state_stops_the_arm_and_its_port_does_no_work():
    s = core(D=0)
    for m in range(100):                                # moving under a command
        s.measure(m)
        s.actuate(m, [ForwardPacket(m, 0.05, 0.0)])
    assert s.plant.v_s > 0.01
    E_s = s.E_s_J
    recs = []
    for m in range(100, 400):
        s.measure(m)
        recs.append(s.actuate(m, [ForwardPacket(m, 0.05, 0.0)], safe=True))
    assert all(r.safe and r.v_sd_mps == 0.0 for r in recs) and s.n_safe == 300
    assert s.E_s_J == E_s                               # f_s·v_sd = 0 over every safe tick
    assert abs(recs[-1].v_s_mps) < 1e-3                 # the velocity loop brought it to rest
    r = s.actuate(400, [ForwardPacket(400, 0.05, 0.0)])
    assert not r.safe and r.v_sd_mps == 0.05            # commands apply again
