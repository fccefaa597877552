"""The slave's plant under the robot contract (tdpc_net.robot), against the model it stands in for."""

import pytest

from tdpc_net.controllers import registry
from tdpc_net.master import MasterCore
from tdpc_net.messages import RobotState
from tdpc_net.robot import ExternalRobot
from tdpc_net.scenario import Scenario, ScenarioError
from tdpc_net.slave import SlaveCore
from tdpc_net.slave_plant import slave_plant


def test_the_port_energy_is_the_command_each_reading_names_against_its_impulse():
    r = ExternalRobot(K=5.0, dt_s=0.01, timeout_s=0.05, playout_ticks=2)
    r.take(2, [])
    r.advance(0.1)                                       # tick 2 serves slot 0: v_sd = 0.1
    r.take(3, [(0, RobotState(0.0, 0.0, 0.5, 0.004, -1, True))])          # before any command: none booked
    r.advance(-0.2)                                      # slot 1
    r.take(4, [(2, RobotState(0.0, 0.0, 0.5, 0.010, 1, True)), (1, RobotState(0.0, 0.0, 0.5, 0.007, 0, True))])
    assert r.E_s_cont_J == pytest.approx(0.1 * 0.003 + (-0.2) * 0.003)
    assert r.impulse_Ns == pytest.approx(0.006) and r.in_contact and (r.n_states, r.n_stale) == (3, 0)
    assert r.held_work_J(9.0, 9.0) == pytest.approx(r.E_s_cont_J) and r.held_work_J(9.0, 9.0) == 0.0
    assert not r.lost(9) and r.lost(10)


def test_fed_the_model_tick_by_tick_the_slave_runs_as_with_the_model():
    """The model's own readings through the contract, with no latency: the same run to rounding."""
    sc = Scenario().with_overrides({"timing.duration_s": 3.0})
    D = sc.playout_ticks
    master, master2 = MasterCore(sc, control=registry.master(sc)), MasterCore(sc, control=registry.master(sc))
    model = SlaveCore(sc, control=registry.slave(sc))
    robot = ExternalRobot(sc.environment.K, sc.timing.dt_s, 0.05, D)
    ext = SlaveCore(sc, control=registry.slave(sc), plant=robot)
    twin = slave_plant(sc.slave, sc.environment, sc.timing.dt_s)      # the robot's own arm
    I, applied, fwd, fwd2 = 0.0, -1, [], []
    for m in range(sc.n_ticks):
        robot.take(m, [(m, RobotState(twin.x_s, twin.v_s, twin.f_s_N, I, applied, True))])
        b1, b2 = model.measure(m), ext.measure(m)
        p1, _ = master.step(m, [b1] if b1 else [])
        p2, _ = master2.step(m, [b2] if b2 else [])
        fwd.append(p1)
        fwd2.append(p2)
        a = model.actuate(m, [fwd[m - D]] if m >= D else [])
        b = ext.actuate(m, [fwd2[m - D]] if m >= D else [])
        twin.advance(b.v_sd_mps)
        I += twin.impulse_Ns
        applied = b.n if b.n >= 0 else -1
        assert (b.v_sd_mps, b.x_s_m, b.f_s_N) == pytest.approx((a.v_sd_mps, a.x_s_m, a.f_s_N), abs=1e-12)
        assert b.E_s_cont_J == pytest.approx(a.E_s_cont_J, abs=1e-12)
        assert b.E_in_s_J == pytest.approx(a.E_in_s_J, abs=1e-12)


def test_a_new_robot_process_starts_its_sequence_and_its_impulse_afresh():
    r = ExternalRobot(K=5.0, dt_s=0.01, timeout_s=0.05, playout_ticks=0)
    r.take(0, [(0, RobotState(0.0, 0.0, 0.0, 0.0, -1, False))])
    r.advance(0.5)
    r.take(1, [(700, RobotState(0.0, 0.0, 1.0, 0.02, 0, True))])
    r.restarted()
    r.take(2, [(0, RobotState(0.0, 0.0, 1.0, 0.0, -1, True)), (1, RobotState(0.0, 0.0, 1.0, 0.001, -1, True))])
    assert (r.n_stale, r.n_restarts, r.heard_tick) == (0, 1, 2)
    assert r.E_s_cont_J == pytest.approx(0.5 * 0.02)


def test_bad_robot_keys_are_named():
    with pytest.raises(ScenarioError, match=r"slave.robot: unknown 'ros'; choose one of model, external"):
        Scenario().with_overrides({"slave.robot": "ros"})
    with pytest.raises(ScenarioError, match=r"slave.robot_timeout_s: must be > 0"):
        Scenario().with_overrides({"slave.robot_timeout_s": 0.0})


def test_the_offline_simulator_says_it_has_no_robot_process():
    from tdpc_net.simulator import simulate
    with pytest.raises(ScenarioError, match=r"slave.robot = 'external'.*slave.plant = mujoco"):
        simulate(Scenario().with_overrides({"slave.robot": "external"}))


def test_a_robot_that_reports_its_work_is_booked_by_it_and_its_commands_carry_the_allowance():
    """A robot that cuts its setpoint within a command (``controller.plant_rate_guard``) applied less than the
    command: the slave books the robot's own ∫ v·f_s dt, not v_sd·ΔI; a new process's work starts afresh."""
    r = ExternalRobot(K=5.0, dt_s=0.01, timeout_s=0.05, playout_ticks=0)
    r.take(0, [(0, RobotState(0.0, 0.0, 0.0, 0.0, -1, False, 0.0))])
    r.advance(0.5, allowance_J=0.002)
    assert r.allowance_J == 0.002
    r.take(1, [(1, RobotState(0.0, 0.0, 1.0, 0.01, 0, True, 0.0015))])    # v_sd·ΔI would be 5 mJ
    assert r.E_s_cont_J == pytest.approx(0.0015) and r.held_work_J(0.5, 0.01) == pytest.approx(0.0015)
    r.restarted()
    r.take(2, [(0, RobotState(0.0, 0.0, 1.0, 0.0, -1, True, 0.0)), (1, RobotState(0.0, 0.0, 1.0, 0.001, 0, True,
                                                                                    0.0004))])
    assert r.E_s_cont_J == pytest.approx(0.0019) and r.n_unknown_command == 0
    r.advance(0.5)
    assert r.allowance_J is None                                              # no guard asked


def test_the_plant_rate_guard_needs_a_plant_with_steps():
    with pytest.raises(ScenarioError, match=r"controller.plant_rate_guard: .* the built-in slave plant "
                                            r"\(slave.plant = model\) has none within a tick; set slave.plant = mujoco"):
        Scenario().with_overrides({"controller.plant_rate_guard": True})
    # a robot process of one's own may run it: the slave sends the allowance (the built-in arm ignores it)
    sc = Scenario().with_overrides({"controller.plant_rate_guard": True, "slave.robot": "external"})
    assert sc.controller.plant_rate_guard and sc.slave.plant == "model"
