"""The master's plant under the device contract (tdpc_net.device), against the model it stands in for."""

import math

import pytest

from tdpc_net.controllers import registry
from tdpc_net.device import ExternalDevice
from tdpc_net.master import MasterCore
from tdpc_net.master_plant import master_plant
from tdpc_net.messages import DeviceState
from tdpc_net.scenario import Scenario, ScenarioError
from tdpc_net.simulator import simulate


def device(dt_s=0.01, timeout_s=0.05):
    return ExternalDevice(Scenario().excitation, dt_s, timeout_s)


def test_the_port_energy_is_the_force_each_reading_names_over_its_travel():
    d = device()
    d.take(0, [])
    d.advance(2.0)                    # f_m(0) = 2 N
    d.take(1, [(0, DeviceState(0.1, 0.0, 0.0, -1))])     # before any force: none booked
    d.advance(-1.0)                   # f_m(1) = −1 N
    d.take(2, [(2, DeviceState(0.4, 0.0, 0.0, 1)), (1, DeviceState(0.3, 0.0, 0.0, 0))])   # out of order
    assert d.E_m_cont_J == pytest.approx(2.0 * 0.2 + (-1.0) * 0.1)
    assert (d.x_m, d.n_states, d.n_stale, d.n_gaps) == (0.4, 3, 0, 0)
    assert d.held_work_J(5.0, 0.0, 9.0) == pytest.approx(0.3) and d.held_work_J(5.0, 0.0, 9.0) == 0.0


def test_gaps_stale_readings_and_unknown_forces_are_counted():
    d = device()
    d.take(0, [(0, DeviceState(0.0, 0.0, 0.0, -1))])
    d.advance(1.0)
    d.take(1, [(3, DeviceState(0.1, 0.0, 0.0, 0)), (2, DeviceState(0.5, 0.0, 0.0, 0))])
    d.take(2, [(2, DeviceState(0.9, 0.0, 0.0, 0)), (4, DeviceState(0.2, 0.0, 0.0, 7))])
    assert (d.n_gaps, d.n_stale, d.n_unknown_force) == (1, 1, 1)
    assert d.E_m_cont_J == pytest.approx(1.0 * 0.5 + 1.0 * -0.4)      # the unknown force books nothing


def test_a_silent_device_is_lost_after_the_timeout_and_back_with_its_next_reading():
    d = device(dt_s=0.01, timeout_s=0.05)
    assert d.timeout_ticks == 5
    d.take(3, [(0, DeviceState(0.0, 0.0, 0.0, -1))])
    assert not d.lost(8) and d.lost(9)
    d.take(9, [(1, DeviceState(0.0, 0.0, 0.0, -1))])
    assert not d.lost(9)


def test_fed_the_model_tick_by_tick_the_master_runs_as_with_the_model():
    """The model's own readings through the contract, with no latency: the same run to rounding."""
    sc = Scenario().with_overrides({"timing.duration_s": 2.0, "delay.tf_s": 0.0, "delay.tb_s": 0.0})
    model = MasterCore(sc, control=registry.master(sc))
    ext = MasterCore(sc, control=registry.master(sc), plant=device(sc.timing.dt_s))
    twin = master_plant(sc.operator, sc.master, sc.timing.dt_s, sc.excitation)   # the device's own model
    applied = -1
    for n in range(sc.n_ticks):
        x, v, _, _, f_h = twin.sample(n * sc.timing.dt_s)
        ext.plant.take(n, [(n, DeviceState(x, v, f_h, applied))])
        _, a = model.step(n)
        _, b = ext.step(n)
        twin.advance(b.f_m_N)
        applied = n
        assert (b.x_m_m, b.v_m_mps) == pytest.approx((a.x_m_m, a.v_m_mps), abs=1e-12)
        assert b.E_m_cont_J == pytest.approx(a.E_m_cont_J, abs=1e-12)
        assert b.E_in_m_J == pytest.approx(a.E_in_m_J, abs=1e-12)


def test_the_offline_simulator_says_it_has_no_device_process():
    sc = Scenario().with_overrides({"master.device": "external"})
    with pytest.raises(ScenarioError, match=r"master.device = 'external'.*tdpc-net demo"):
        simulate(sc)


@pytest.mark.parametrize("key, value, match", [
    ("master.device", "haptic", r"master.device: unknown 'haptic'; choose one of model, external"),
    ("master.device_timeout_s", 0.0, r"master.device_timeout_s: must be > 0"),
])
def test_bad_device_keys_are_named(key, value, match):
    with pytest.raises(ScenarioError, match=match):
        Scenario().with_overrides({key: value})


def test_no_reading_yet_is_rest_and_an_unmeasured_hand_force():
    d = device()
    x, v, v_cmd, x_cmd, f_h = d.sample(0.25)
    assert (x, v) == (0.0, 0.0) and math.isnan(f_h)
    assert v_cmd == pytest.approx(Scenario().excitation.v_cmd_mps(0.25))


def test_a_new_device_process_starts_its_sequence_afresh():
    d = device()
    d.take(0, [(0, DeviceState(0.0, 0.0, 0.0, -1))])
    d.advance(1.0)
    d.take(1, [(500, DeviceState(0.2, 0.0, 0.0, 0))])
    d.restarted()
    d.take(2, [(0, DeviceState(0.0, 0.0, 0.0, -1)), (1, DeviceState(0.01, 0.0, 0.0, -1))])
    assert (d.x_m, d.n_stale, d.n_restarts, d.heard_tick) == (0.01, 0, 1, 2)
    assert d.E_m_cont_J == pytest.approx(1.0 * 0.2)        # the jump back to its start books nothing
