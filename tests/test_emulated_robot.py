"""The robot contract with real processes: the arm as a demo's fourth process (docs/devices.md).

The slave takes its arm from ``tdpc-net robot`` over Zenoh — the built-in plant or a
MuJoCo model behind the contract — books the slave port's energy from the impulses
and commands the robot reports, goes to its safe state when the robot is silent for
``slave.robot_timeout_s`` and resumes when a new one is heard.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from realrun import verified
from tdpc_net.analysis.verdict import Bounds

pytestmark = pytest.mark.realtime      # real processes over real Zenoh (tests/conftest.py)

DT_NS = 10_000_000


def run(demo, tmp_path, duration_s: float, *extra: str):
    save = tmp_path / "run.rrd"
    d = demo("--set", "slave.robot=external", "--duration", str(duration_s), "--json", "--save", str(save),
             "--out", str(tmp_path / "out"), *extra)
    t0 = int(d.wait_line(r"^running: t0 = (\d+) ns").group(1))
    return d, t0, save


@pytest.mark.parametrize("scenario", ["paper", "mujoco-spring"])
def test_the_robot_process_is_the_slave_s_arm_and_both_count_the_same_port_energy(demo, tmp_path, scenario):
    if scenario.startswith("mujoco"):
        pytest.importorskip("mujoco", reason="MuJoCo is missing: pip install -e '.[mujoco]' (the mujoco extra)")
    d, _, save = run(demo, tmp_path, 8, "--scenario", scenario)
    d.wait_line(r"^robot pid \d+ on tcp/127\.0\.0\.1:\d+")
    rc, out = d.finish()
    m = json.loads(out)
    assert rc == 0 and m["stable"] and m["passive"], m.get("events")
    slave, robot = m["robot"]["slave"], m["robot"]["process"]
    assert slave["rx"]["invalid"] == 0 and slave["gaps"] == 0 and slave["unknown_command"] == 0
    assert slave["lost"] == 0 and slave["safe_ticks"] == 0 and slave["states"] >= 0.95 * 8 * 1000
    assert robot["rx"]["received"] == slave["sent"] and robot["safe_ticks"] == 0
    assert abs(slave["E_s_cont_J"] - robot["E_s_cont_J"]) <= 0.01 * abs(robot["E_s_cont_J"])
    assert np.ptp(verified(save).columns("slave")["x_s_m"]) > 0.01      # the arm moved, as the robot read it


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
    assert kill_tick <= lost["tick"] <= kill_tick + 5 + 3            # slave.robot_timeout_s = 0.05 s at 10 ms
    cols = verified(save).columns("slave")
    span = (cols["m"] >= lost["tick"]) & (cols["m"] < back["tick"])
    assert np.all(cols["safe"][span] > 0) and np.all(cols["v_sd_mps"][span] == 0.0)   # it commands rest
    assert np.ptp(cols["E_s_J"][span]) == 0.0                        # and its port does no work
    assert m["robot"]["slave"]["restarts"] == 1 and back["tick"] < 600
    assert m["stable"] and m["min_W_true_J"] >= Bounds().passive_bound_J(m["E_in_m_J"])
