"""The device contract with real processes: the emulated device as a demo's fourth process (docs/devices.md).

The master takes its handle from ``tdpc-net device`` over Zenoh, books the
port's energy from the forces the device reports it displayed, goes to its safe
state when the device is silent for ``master.device_timeout_s`` and resumes when
it is back; a frame that is not the device's is counted, never applied.
"""

from __future__ import annotations

import json
import os
import re
import signal
import threading
import time

import numpy as np
import pytest

from realrun import put_as_stranger, verified
from tdpc_net import wire
from tdpc_net.analysis.verdict import Bounds
from tdpc_net.messages import DeviceState

pytestmark = pytest.mark.realtime      # real processes over real Zenoh (tests/conftest.py)

DT_NS = 10_000_000
EXTERNAL = ("--set", "master.device=external")


def run(demo, tmp_path, duration_s: float, *extra: str):
    save = tmp_path / "run.rrd"
    d = demo(*EXTERNAL, "--duration", str(duration_s), "--json", "--save", str(save),
             "--out", str(tmp_path / "out"), *extra)
    t0 = int(d.wait_line(r"^running: t0 = (\d+) ns").group(1))
    return d, t0, save


def test_the_emulated_device_drives_the_master_and_both_count_the_same_port_energy(demo, tmp_path):
    d, _, save = run(demo, tmp_path, 8)
    assert re.match(r"device pid \d+ on tcp/127\.0\.0\.1:\d+", d.wait_line(r"^device pid").string)
    rc, out = d.finish()
    m = json.loads(out)
    assert rc == 0 and m["stable"] and m["passive"], m.get("events")
    master, device = m["device"]["master"], m["device"]["process"]
    assert master["rx"]["invalid"] == 0 and master["gaps"] == 0 and master["unknown_force"] == 0
    assert master["lost"] == 0 and master["safe_ticks"] == 0 and m["device"]["events"] == []
    assert master["states"] >= 0.95 * 8 * 1000           # the device's 1 kHz, every reading taken
    assert device["rx"]["received"] == master["sent"] == 800 and device["safe_ticks"] == 0
    # the master's ledger is the device's own, but for the readings after the master's last tick
    assert abs(master["E_m_cont_J"] - device["E_m_cont_J"]) <= 0.01 * abs(device["E_m_cont_J"])
    rec = verified(save)
    x = rec.columns("master")["x_m_m"]
    assert np.ptp(x) > 0.01                               # the handle moved, as the device read it


def test_a_killed_device_puts_the_master_in_its_safe_state_until_the_restarted_one_is_heard(demo, tmp_path):
    d, t0, save = run(demo, tmp_path, 7)
    threading.Event().wait(max(t0 + 2 * 10**9 - time.time_ns(), 0) / 1e9)
    os.kill(d.child_pids()["device"], signal.SIGKILL)
    kill_tick = (time.time_ns() - t0) / DT_NS
    rc, out = d.finish(timeout=60)
    m = json.loads(out)
    events = " ".join(m["events"])
    assert "fault: device exited with signal 9" in events and "fault: device restarted as pid" in events
    lost, back = m["device"]["events"]
    assert (lost["device"], back["device"]) == ("lost", "back")
    timeout_ticks = 5                                     # master.device_timeout_s = 0.05 s at 10 ms
    assert kill_tick <= lost["tick"] <= kill_tick + timeout_ticks + 3
    rec = verified(save)
    cols = rec.columns("master")
    n = rec.series["/master/velocity"]["@tick"]
    span = (n >= lost["tick"]) & (n < back["tick"])
    assert span.sum() == back["tick"] - lost["tick"] == m["device"]["master"]["safe_ticks"]
    assert m["device"]["master"]["restarts"] == 1 and m["device"]["master"]["stale"] == 0
    assert np.all(cols["safe"][span] > 0) and np.all(cols["f_m_N"][span] == 0.0)
    assert np.ptp(cols["E_m_J"][span]) == 0.0             # nothing crosses the master port
    assert back["tick"] < 600                             # resumed with the new device, before the end
    assert m["stable"] and m["min_W_true_J"] >= Bounds().passive_bound_J(m["E_in_m_J"])


def test_frames_that_are_not_the_device_s_are_counted_and_never_applied(demo, tmp_path):
    session = "device-hostile-" + os.urandom(3).hex()
    d, t0, _ = run(demo, tmp_path, 4, "--session", session)
    forged = DeviceState(0.5, 50.0, 0.0, -1)             # a handle flung at 50 m/s
    bogus = [b"\x00" * 20, wire.encode("dst", "other", 0, time.time_ns(), forged, src=7),
             wire.encode("dfc", session, 0, time.time_ns(), wire.DeviceForce(1, 1.0), src=7)]
    put_as_stranger(d, f"tdpc/{session}/device/state", t0,
                    lambda seq: [*bogus, wire.encode("dst", session, seq, time.time_ns(), forged, src=7)])
    rc, out = d.finish()
    m = json.loads(out)
    rx = m["device"]["master"]["rx"]
    assert rc == 0 and m["stable"] and m["peak_v_m_mps"] < 1.0        # never applied
    assert rx["invalid_reasons"]["crc"] == 20 and rx["invalid_reasons"]["session"] == 20
    assert rx["invalid_reasons"]["wrong kind"] == 20 and rx["invalid_reasons"]["second source"] == 20
