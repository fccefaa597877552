"""The robot contract with real processes: the arm as a demo's fourth process (docs/devices.md).

The slave takes its arm from ``tdpc-net robot`` over Zenoh — the built-in plant or a
MuJoCo model behind the contract — books the slave port's energy from the impulses
and commands the robot reports, records every state it took (``/robot/state``), goes
to its safe state when the robot is silent for ``slave.robot_timeout_s`` and resumes
when a new one is heard; a frame that is not the robot's is counted, never applied.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from realrun import put_as_stranger, verified
from tdpc_net import wire
from tdpc_net.analysis.verdict import Bounds
from tdpc_net.io.entities import ROBOT_STATE
from tdpc_net.messages import RobotCommand, RobotState

pytestmark = pytest.mark.realtime      # real processes over real Zenoh (tests/conftest.py)

DT_NS = 10_000_000


def run(demo, tmp_path, duration_s: float, *extra: str):
    save = tmp_path / "run.rrd"
    d = demo("--set", "slave.robot=external", "--duration", str(duration_s), "--json", "--save", str(save),
             "--out", str(tmp_path / "out"), *extra)
    t0 = int(d.wait_line(r"^running: t0 = (\d+) ns").group(1))
    return d, t0, save


def hostile_frames(d, session: str, t0: int) -> None:
    """20 rounds of frames that are not the robot's: bytes, another session's, a command on the state key,
    and a well-formed state from a second source that flings the arm at 50 m/s against 100 N."""
    forged = RobotState(0.5, 50.0, 100.0, 0.0, -1, True)
    bogus = [b"\x00" * 20, wire.encode("rst", "other", 0, time.time_ns(), forged, src=7),
             wire.encode("rcm", session, 0, time.time_ns(), RobotCommand(1, 1.0), src=7)]
    put_as_stranger(d, f"tdpc/{session}/robot/state", t0,
                    lambda seq: [*bogus, wire.encode("rst", session, seq, time.time_ns(), forged, src=7)])


#: the slave's ledger and the robot's agree to 1 %, or to 10 µJ on a run whose port moved less than 1 mJ (the
#: guarded contact: the readings after the slave's last tick are a few µJ)
LEDGER_REL, LEDGER_FLOOR_J = 0.01, 1e-3


@pytest.mark.parametrize("scenario", ["paper", "mujoco-spring", "mujoco-contact"])
def test_the_robot_process_is_the_slave_s_arm_both_count_the_same_port_energy_and_strangers_change_nothing(
        demo, tmp_path, scenario):
    if scenario.startswith("mujoco"):
        pytest.importorskip("mujoco", reason="MuJoCo is missing: pip install -e '.[mujoco]' (the mujoco extra)")
    session = "robot-" + os.urandom(3).hex()
    d, t0, save = run(demo, tmp_path, 8, "--scenario", scenario, "--session", session)
    d.wait_line(r"^robot pid \d+ on tcp/127\.0\.0\.1:\d+")
    hostile_frames(d, session, t0)
    rc, out = d.finish()
    m = json.loads(out)
    assert rc == 0 and m["stable"] and m["passive"], m.get("events")
    slave, robot = m["robot"]["slave"], m["robot"]["process"]
    assert slave["gaps"] == 0 and slave["unknown_command"] == 0 and slave["stale"] == 0
    assert slave["rx"]["invalid_reasons"] == {"crc": 20, "session": 20, "wrong kind": 20, "second source": 20}
    assert slave["lost"] == 0 and slave["safe_ticks"] == 0 and slave["states"] >= 0.95 * 8 * 1000
    assert robot["rx"]["received"] == slave["sent"] and robot["safe_ticks"] == 0
    assert abs(slave["E_s_cont_J"] - robot["E_s_cont_J"]) <= LEDGER_REL * max(abs(robot["E_s_cont_J"]), LEDGER_FLOOR_J)
    assert m["min_E_cont_J"] >= m["passive_bound_J"] and m["contact_fraction"] > 0.0   # mujoco-contact: guarded
    rec = verified(save)
    assert np.ptp(rec.columns("slave")["x_s_m"]) > 0.01      # the arm moved, as the robot read it
    states = rec.series[ROBOT_STATE]                          # every state taken, the strangers' none
    assert len(states["x_s_m"]) == slave["states"] and np.max(np.abs(states["v_s_mps"])) < 1.0
    assert np.max(np.abs(rec.columns("slave")["f_s_N"])) < 10.0
    assert np.all(np.diff(states["@tick"]) >= 0) and 0.0 <= np.median(states["age_s"]) < 0.01


def test_a_killed_robot_puts_the_slave_in_its_safe_state_until_the_restarted_one_is_heard(demo, tmp_path):
    d, t0, save = run(demo, tmp_path, 7)
    threading.Event().wait(max(t0 + 2 * 10**9 - time.time_ns(), 0) / 1e9)
    os.kill(d.child_pids()["robot"], signal.SIGKILL)
    kill_tick = (time.time_ns() - t0) / DT_NS
    rc, out = d.finish(timeout=60)
    m = json.loads(out)
    events = " ".join(m["events"])
    assert "fault: robot exited with signal 9" in events and "fault: robot restarted as pid" in events
    lost, back = m["robot"]["events"]
    assert (lost["robot"], back["robot"]) == ("lost", "back")
    rec = verified(save)
    took = rec.series[ROBOT_STATE]["@tick"]
    last = int(took[took < lost["tick"]].max())                      # the dead robot's last state, taken here
    timeout_ticks = 5                                                # slave.robot_timeout_s = 0.05 s at 10 ms
    assert last <= kill_tick + 1 and lost["tick"] == last + timeout_ticks + 1    # the timeout + one slot
    cols = rec.columns("slave")
    span = (cols["m"] >= lost["tick"]) & (cols["m"] < back["tick"])
    assert np.all(cols["safe"][span] > 0) and np.all(cols["v_sd_mps"][span] == 0.0)   # it commands rest
    assert np.ptp(cols["E_s_J"][span]) == 0.0                        # and its port does no work
    assert m["robot"]["slave"]["restarts"] == 1 and back["tick"] < 600
    assert m["stable"] and m["min_W_true_J"] >= Bounds().passive_bound_J(m["E_in_m_J"])
    assert all(d["accounted"] for d in m["network_directions"].values())    # every packet through the relay
