"""Real processes over real Zenoh on loopback: the demo as users run it.

Every test starts the launcher in its own process group and kills that group
in the end, whatever happened; waits are on conditions (a line on stderr, a
process exit) with timeouts, never sleeps.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from realrun import verified
from tdpc_net import wire
from tdpc_net.io import readback
from tdpc_net.runtime.child import command

pytestmark = pytest.mark.realtime      # real processes over real Zenoh (tests/conftest.py)

REQUIRED = {"controller", "dt_s", "tf_s", "tb_s", "duration_s", "stable", "min_W_J", "final_W_J",
            "min_W_true_J", "final_E_cont_J", "rms_track_mps", "rms_f_pred_N", "peak_f_pc_N",
            "peak_v_pc_mps", "pc_activations", "case_counts", "wall_s"}


def _frame(items) -> bytes:
    import zlib

    import msgpack
    payload = msgpack.packb(items, use_bin_type=True)
    return payload + zlib.crc32(payload).to_bytes(4, "big")


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    # a zombie has exited (its parent, the launcher, reaps it); it may be reaped between the calls
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"
    except FileNotFoundError:
        return True


def test_demo_runs_end_to_end_and_prints_one_json_object(demo, tmp_path):
    save = tmp_path / "e2e.rrd"
    d = demo("--duration", "4", "--json", "--save", str(save))
    rc, out = d.finish()
    assert rc == 0, "\n".join(d.lines) + "\n" + out
    m = json.loads(out)
    assert REQUIRED <= m.keys() and m["realtime"] and m["profile"] == "paper"
    assert m["stable"] and m["passive"]
    for direction in ("fwd", "bwd"):
        x = m["network_directions"][direction]
        assert x["accounted"], x
        assert x["sent"] > 300 and x["invalid"] == 0
    for role in ("master", "slave"):
        t = m["timing"][role]
        assert t["ticks"] == 400 and {"p50", "p99", "max"} <= t["period_error_us"].keys()
    assert all(gone(pid) for pid in d.child_pids().values())
    # how far behind the run its stream was: the newest tick a poll sent was fresher than its oldest
    lag = m["live_lag_s"]
    assert lag["polls"] >= 1 and 0 < lag["newest"]["max"] <= lag["oldest"]["max"] < 10

    # one recording of the whole run: every process's streams, one recording id
    assert m["recording"] == str(save)
    rec = verified(save)
    assert rec.recording_id == m["recording_id"]
    for role in ("master", "slave"):
        assert len(rec.columns(role)["v_m_mps"]) == 400            # missed ticks are booked too
        t, missed = rec.series[f"/timing/{role}"], m["timing"][role]["missed_deadlines"]
        assert len(t["@tick"]) == 400 - missed                      # only the executed ticks
        trailing = 399 - t["@tick"][-1]                             # missed after the last executed tick
        assert t["missed_total"][-1] == missed - trailing
    for direction in ("fwd", "bwd"):
        x = m["network_directions"][direction]
        msgs = rec.series[f"/relay/{direction}/message"]
        assert len(msgs["seq"]) == x["delivered"]
        counts = rec.series[f"/relay/{direction}/counts"]
        assert counts["delivered"][-1] == x["delivered"]
    # tdpc-net report reads it back and prints what the demo printed
    p = subprocess.run([*command(), "report", str(save), "--json"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    again = json.loads(p.stdout)
    usage, usage_again = m.pop("usage"), again.pop("usage")
    assert usage_again == {r: usage[r] for r in ("master", "slave", "relay")}
    m.pop("recording")
    memory = m.pop("memory")                      # the launcher's own sampling: not in the data streams
    assert set(memory) == {"master", "slave", "relay", "launcher"}
    assert all(x["samples"] >= 3 and x["rss_max_mib"] > 10 for x in memory.values())
    assert again == m


def test_zenohs_own_log_follows_rust_log_to_stderr_and_leaves_stdout_to_the_result(tmp_path):
    p = subprocess.Popen([*command(), "demo", "--duration", "2", "--json", "--save", str(tmp_path / "z.rrd")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                         env={**os.environ, "RUST_LOG": "info"})
    try:
        out, err = p.communicate(timeout=90)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 0, err
    assert json.loads(out)["stable"]                     # the whole of stdout is the one object
    assert re.search(r"\bINFO\b.*zenoh", err)             # and Zenoh logged, on stderr


@pytest.mark.parametrize("how", ["set", "scenario file"])
def test_the_scenarios_duration_is_the_runs_when_no_flag_says_otherwise(demo, tmp_path, how):
    if how == "set":
        args, ticks = ("--set", "timing.duration_s=4"), 400
    else:
        f = tmp_path / "three.toml"
        f.write_text("[timing]\nduration_s = 3.0\n")
        args, ticks = ("--scenario", str(f)), 300
    d = demo(*args, "--json")
    rc, out = d.finish()
    assert rc == 0, "\n".join(d.lines)
    m = json.loads(out)
    assert m["duration_s"] == ticks / 100
    assert m["timing"]["master"]["ticks"] == m["timing"]["slave"]["ticks"] == ticks


def test_realtime_agrees_with_the_offline_simulation(demo):
    d = demo("--duration", "10", "--json")
    rc, out = d.finish()
    assert rc == 0, "\n".join(d.lines)
    rt = json.loads(out)
    p = subprocess.run([*command(), "simulate", "--profile", "paper",
                        "--duration", "10", "--json"], capture_output=True, text=True, timeout=60)
    off = json.loads(p.stdout)
    assert rt["stable"] and off["stable"]
    assert rt["passive"] == off["passive"]
    assert rt["rms_track_mps"] == pytest.approx(off["rms_track_mps"], rel=0.2)
    # the real round trip is the offline one plus the transport (≤ 2 ticks at 10 ms)
    assert 0 <= rt["round_trip_ticks"] - off["round_trip_ticks"] <= 2


@pytest.mark.parametrize("profile, dt", [("paper", 0.01), ("jitter", 0.01), ("paper", 0.001), ("jitter", 0.001)])
def test_the_physical_energy_of_a_real_time_run_stays_above_the_bound_read_back_from_its_file(
        demo, tmp_path, profile, dt):
    """min E_cont of the default controller, from the saved .rrd by Rerun's reader (docs/metrics.md)."""
    save = tmp_path / "energy.rrd"
    d = demo("--profile", profile, "--dt", str(dt), "--duration", "8", "--json", "--save", str(save))
    rc, out = d.finish()
    assert rc == 0, "\n".join(d.lines) + "\n" + out
    m = json.loads(out)
    net = verified(save).series["/run/energy/continuous_net"]
    E, lowest = np.asarray(net["E_cont_net_J"]), np.asarray(net["lowest_E_cont_J"])
    assert len(E) >= 0.99 * m["duration_s"] / dt                      # master tick m with slave tick m
    np.testing.assert_array_equal(lowest, np.minimum.accumulate(np.minimum(E, 0.0)))
    assert m["min_E_cont_J"] == min(lowest[-1], m["final_E_cont_J"], 0.0)
    assert m["passive_bound_J"] <= m["min_E_cont_J"] and m["passive"] and m["stable"]


def test_real_time_and_offline_agree_on_the_physical_energy_at_the_same_round_trip(demo):
    """The real round trip is a tick longer than the sampler's (a backward packet due at a tick is read
    at the next); offline at that round trip, the continuous energies agree within the bound."""
    from tdpc_net.delay import ConstantDelay
    from tdpc_net.metrics import compute
    from tdpc_net.scenario import Scenario
    from tdpc_net.simulator import simulate
    d = demo("--duration", "10", "--json")
    rc, out = d.finish()
    assert rc == 0, "\n".join(d.lines)
    rt = json.loads(out)
    sc = Scenario().with_overrides({"timing.duration_s": 10.0})
    D, k = rt["playout_ticks"], rt["round_trip_ticks"]
    off = compute(simulate(sc, forward=ConstantDelay(0.2), backward=ConstantDelay((k - D) * 0.01),
                           playout_ticks=D))
    assert off["round_trip_ticks"] == k
    tolerance = -rt["passive_bound_J"]
    assert rt["min_E_cont_J"] == pytest.approx(off["min_E_cont_J"], abs=tolerance)
    assert rt["final_E_cont_J"] == pytest.approx(off["final_E_cont_J"], abs=tolerance)
    assert rt["passive"] and off["passive"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_mid_run_stops_all_three_within_a_second(demo, sig, tmp_path):
    save = tmp_path / "stopped.rrd"
    d = demo("--duration", "60", "--save", str(save))
    grid_t0 = int(d.wait_line(r"^running: t0 = (\d+) ns").group(1))
    pids = d.child_pids()
    assert set(pids) == {"master", "slave", "relay"}
    # mid-run: half a second past the grid start the run announced
    threading.Event().wait(max(grid_t0 + 500_000_000 - time.time_ns(), 0) / 1e9)
    t0 = time.monotonic()
    d.proc.send_signal(sig)
    while not all(gone(pid) for pid in pids.values()):      # poll the exit, bounded
        assert time.monotonic() - t0 < 1.0, "a child outlived the 1 s bound"
        threading.Event().wait(0.01)
    rc, out = d.finish(timeout=30)
    assert rc == 1 and "stopped early" in out
    # a valid, merged recording with all three processes' data up to the stop
    rec = verified(save)
    stopped_at_tick = (time.time_ns() - grid_t0) // 10_000_000
    for role in ("master", "slave"):
        report = rec.json(f"/{role}/report")
        assert report["stopped_early"]
        ticks = rec.columns(role)["v_m_mps"].size
        assert ticks == report["timing"]["ticks"] and 40 <= ticks <= stopped_at_tick
    relay = rec.json("/relay/report")
    assert relay["stopped_early"]
    assert len(rec.series["/relay/fwd/message"]["seq"]) == relay["counts"]["fwd"]["delivered"] > 0


def test_a_killed_process_loses_only_its_last_block_and_nobody_elses_data(demo, tmp_path):
    save = tmp_path / "killed.rrd"
    d = demo("--duration", "60", "--json", "--save", str(save), "--no-restart")
    grid_t0 = int(d.wait_line(r"^running: t0 = (\d+) ns").group(1))
    pids = d.child_pids()
    threading.Event().wait(max(grid_t0 + 2_000_000_000 - time.time_ns(), 0) / 1e9)   # 2 s into the run
    os.kill(pids["slave"], signal.SIGKILL)
    killed_at_tick = (time.time_ns() - grid_t0) // 10_000_000
    rc, out = d.finish(timeout=30)
    assert rc == 1
    m = json.loads(out)
    assert "slave exited with signal 9" in " ".join(m["events"])
    assert "the run ends: slave is gone and not restarted (--no-restart)" in " ".join(m["events"])
    rec = verified(save)
    slave_ticks = len(rec.series["/slave/velocity"]["@tick"])
    assert killed_at_tick - 2 * 10 - 5 <= slave_ticks <= killed_at_tick   # at most ~0.1 s lost (+ batching)
    master = rec.json("/master/report")                 # the others closed their files normally
    assert rec.columns("master")["v_m_mps"].size == master["timing"]["ticks"] >= killed_at_tick
    assert len(rec.series["/relay/bwd/message"]["seq"]) == rec.json("/relay/report")["counts"]["bwd"]["delivered"]
    assert rec.json("/slave/report") is None


def test_a_signal_during_start_up_leaves_nothing_behind(demo):
    d = demo("--duration", "60")
    d.wait_line(r"^relay pid")
    pids = d.child_pids()
    t0 = time.monotonic()
    d.proc.send_signal(signal.SIGTERM)
    rc, _ = d.finish(timeout=10)
    assert time.monotonic() - t0 < 2.0 and rc != 0
    assert pids and all(gone(pid) for pid in pids.values())


def test_a_bad_profile_stops_the_demo_before_it_starts(demo, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[forward]\ndelay_ms = -3\n[backward]\n")
    d = demo("--profile", str(bad), "--duration", "5")
    rc, out = d.finish(timeout=30)
    assert rc == 2 and out == ""
    assert any("bad.toml: [forward]: delay_ms = -3: must be >= 0" in line for line in d.lines)
    assert d.child_pids() == {}


def test_every_message_is_accounted_for_through_loss_duplicates_reorder_and_corruption(demo, tmp_path):
    chaos = tmp_path / "chaos.toml"
    chaos.write_text("""
seed = 7
playout_ms = 140
[forward]
delay_ms = 100
jitter_ms = 5
loss_pct = 5
duplicate_pct = 5
reorder_pct = 5
corrupt_pct = 3
[backward]
delay_ms = 100
jitter_ms = 5
[backward.gemodel]
p_pct = 2
r_pct = 30
""")
    # 16 s: a quarter is 400 ticks, so `stable`'s 99th percentile is not decided by a burst of a few
    # ticks after missed deadlines on a loaded machine (one 8 s CI run failed on one: growth 1.57)
    d = demo("--profile", str(chaos), "--duration", "16", "--json")
    rc, out = d.finish()
    m = json.loads(out)
    f, b = m["network_directions"]["fwd"], m["network_directions"]["bwd"]
    assert f["accounted"] and b["accounted"], (f, b)
    assert f["dropped_by_profile"] > 0 and f["duplicated"] > 0 and f["reordered"] > 0
    assert f["corrupted"] > 0 and f["invalid"] >= f["corrupted"]
    assert b["dropped_by_profile"] > 0
    assert m["network"]["slave_duplicate"] + f["duplicates_at_receiver"] > 0
    assert rc == 0 and m["stable"], {k: m[k] for k in ("peak_v_m_mps", "peak_v_s_mps", "v_growth_last_vs_second_quarter",
                                                        "timing", "events")}


def test_garbage_on_the_session_keys_is_dropped_and_counted(demo):
    import zenoh

    session = "garbage-test-" + os.urandom(3).hex()
    d = demo("--duration", "4", "--json", "--session", session)
    d.wait_line(r"^running:")
    injected = 0
    with zenoh.open(d.stranger_config()) as z:
        pubs = [z.declare_publisher(f"tdpc/{session}/{k}") for k in ("fwd/rx", "bwd/rx", "fwd/tx")]
        deadline = time.monotonic() + 5
        while not all(p.matching_status.matching for p in pubs):   # a condition, not a sleep
            assert time.monotonic() < deadline, "the run's subscribers never matched"
            threading.Event().wait(0.01)
        bogus = [b"", b"\x00" * 30, wire.encode("fwd", "other-session", 0, 0, wire.ForwardPacket(1, 0.1, 0.0)),
                 wire.encode("bwd", session, 0, 0, wire.BackwardPacket(5, 1e9, 0, 4, 0, 0, 0))[:-1] + b"\x00",
                 _frame([["fwd"], 1, session, 0, 0]),               # CRC-valid, a list as the kind
                 wire.encode("fwd", session, 10**6, 1, wire.ForwardPacket(10**9, 0.1, 0.0))]   # stamped long ago
        for _ in range(5):
            for frame in bogus:
                for p in pubs:
                    p.put(frame)
                    injected += 1
    rc, out = d.finish()
    m = json.loads(out)
    assert rc == 0 and m["stable"]
    f, b = m["network_directions"]["fwd"], m["network_directions"]["bwd"]
    assert f["invalid"] > 0 and b["invalid"] > 0 and f["relay_invalid"] > 0
    assert f["accounted"] and b["accounted"]       # the run's own messages are all there


def test_the_relay_applies_the_delays_the_offline_sampler_draws(demo, tmp_path):
    import numpy as np

    from tdpc_net import profiles

    d = demo("--profile", "jitter", "--duration", "3", "--json", "--out", str(tmp_path))
    rc, out = d.finish()
    assert rc == 0, "\n".join(d.lines)
    rec = readback.read(json.loads(out)["recording"])
    prof = profiles.load("jitter")
    for direction, name in (("fwd", "forward"), ("bwd", "backward")):
        log = {**rec.series[f"/relay/{direction}/delay"], **rec.series[f"/relay/{direction}/message"]}
        order = np.argsort(log["seq"], kind="stable")                # the order they were sent in
        stamps = log["@time_ns"][order]                              # stamp − t0
        sampler = prof.sampler(name)
        expected = [sampler.sample(int(s))[0][0] for s in stamps]
        np.testing.assert_array_equal(np.rint(log["profile_delay_s"][order] * 1e9), expected)
        applied = log["applied_delay_s"][order] * 1e9
        assert np.median(np.abs(applied - expected)) < 1_000_000      # within 1 ms, typically
    # each paced process's other threads (Zenoh's) run between its ticks; the relay asks for a short slice
    reports = {role: json.loads((tmp_path / f"{role}.json").read_text()) for role in ("master", "slave", "relay")}
    assert all(r["scheduling"]["policy"] == "other" and r["scheduling"]["background_threads_batch"] >= 4
               for r in reports.values()), {role: r["scheduling"] for role, r in reports.items()}
    assert reports["relay"]["scheduling"]["slice_ns"] == 100_000


def test_a_process_on_its_own_turns_its_spool_into_its_own_recording(tmp_path):
    p = subprocess.run([*command(), "relay", "--session", "alone-" + os.urandom(3).hex(),
                        "--start-timeout", "1", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=60, start_new_session=True)
    assert p.returncode == 3, p.stderr                         # nobody sent a start
    rec = verified(tmp_path / "relay.rrd")
    assert rec.json("/relay/report")["error"] == "no start message"
    assert json.loads((tmp_path / "relay.json").read_text())["error"] == "no start message"


def test_web_serves_the_viewer_on_loopback_until_ctrl_c(demo):
    import urllib.request

    d = demo("--duration", "2", "--web", "--json")
    url = d.wait_line(r"^web viewer: (http://127\.0\.0\.1:\d+/\S*)").group(1)
    with urllib.request.urlopen(url.split("?")[0], timeout=10) as page:
        assert page.status == 200
    d.wait_line(r"serving until Ctrl-C", timeout=60)
    d.proc.send_signal(signal.SIGINT)
    rc, out = d.finish(timeout=30)
    m = json.loads(out)
    assert rc == 0 and m["stable"]
    viewer = next(int(e.split()[-1]) for e in m["events"] if e.startswith("web viewer pid"))
    assert gone(viewer)


class StalledViewer:
    """A TCP server on 127.0.0.1 that accepts every connection and never reads: a viewer that stopped."""

    def __init__(self):
        import socket
        self.server = socket.create_server(("127.0.0.1", 0))
        self.url = f"rerun+http://127.0.0.1:{self.server.getsockname()[1]}/proxy"
        self.held = []
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        while True:
            try:
                conn, _ = self.server.accept()
            except OSError:                           # closed
                return
            self.held.append(conn)

    def close(self):
        self.server.close()
        for conn in self.held:
            conn.close()


def test_a_viewer_that_stops_reading_never_hangs_the_run(demo, tmp_path):
    from tdpc_net.io.rerun_writer import VIEWER_FLUSH_TIMEOUT_S
    viewer = StalledViewer()
    save = tmp_path / "stalled.rrd"
    try:
        d = demo("--duration", "4", "--json", "--save", str(save), "--connect-viewer", viewer.url)
        d.wait_line(r"^running: t0 = ", timeout=60)
        ran = time.monotonic()
        rc, out = d.finish(timeout=60)
        after_s = time.monotonic() - ran - 4.0
    finally:
        viewer.close()
    assert viewer.held, "the demo never connected to the viewer"
    assert rc == 0, "\n".join(d.lines) + "\n" + out       # the run and its file are whole
    m = json.loads(out)
    assert m["stable"] and m["passive"]
    stalled = [e for e in m["events"] if e.startswith(f"viewer {viewer.url}:") and "left behind" in e]
    assert stalled, m["events"]
    assert any("left behind" in line for line in d.lines)   # and said so, not only in the JSON
    # the launcher waited its bound for the viewer, not much more (the summary, the file's close)
    assert after_s < VIEWER_FLUSH_TIMEOUT_S + 25.0, after_s
    rec = verified(save)                                    # the file has its footer and reads back
    assert rec.json("/run/summary")["min_E_cont_J"] == m["min_E_cont_J"]


def test_a_viewer_that_dies_is_reported_with_its_own_last_line_and_the_run_goes_on(demo, tmp_path):
    # no display: the native viewer starts listening, then exits with winit's error
    d = demo("--duration", "3", "--json", "--viewer",
             env={"DISPLAY": None, "WAYLAND_DISPLAY": None, "WAYLAND_SOCKET": None})
    rc, out = d.finish(timeout=90)
    lines = "\n".join(d.lines)
    if rc == 2:                                          # it died before it listened: named at start
        assert "the Rerun viewer exited at start (status" in lines and "DISPLAY" in lines, lines
        return
    assert rc == 0, lines + "\n" + out
    m = json.loads(out)
    assert m["stable"] and m["passive"]
    died = [e for e in m["events"] if re.match(r"native viewer pid \d+ exited \(status [1-9]", e)]
    assert died and "DISPLAY" in died[0] and "Record headless" in died[0], m["events"]
    assert any("exited (status" in line and "DISPLAY" in line for line in d.lines)     # said as it happened


@pytest.mark.parametrize("name", ["wall-contact", "noisy-sensor"])
def test_a_research_scenario_runs_in_real_time_accounted_and_recorded_with_its_environment(demo, tmp_path, name):
    save = tmp_path / f"{name}.rrd"
    d = demo("--scenario", name, "--duration", "4", "--json", "--save", str(save))
    rc, out = d.finish()
    assert rc == 0, "\n".join(d.lines) + "\n" + out
    m = json.loads(out)
    assert m["stable"] and m["passive_W_true"]
    if name == "wall-contact":       # met within a tick, the wall is active by a few mJ (docs/design.md §3.14)
        assert m["passive"] == m["passive_E_cont"] and m["min_E_cont_J"] < 0.0
    else:
        assert m["passive"]
    assert all(m["network_directions"][x]["accounted"] for x in ("fwd", "bwd"))
    rec = verified(save)
    S = rec.columns("slave")
    assert len(S["m"]) == 400
    if name == "wall-contact":
        # free space and wall both met; the force is the wall's law of the recorded position
        contact = S["contact"].astype(bool)
        assert contact.any() and not contact.all() and m["contact_onsets"] >= 1
        x, v, f = S["x_s_m"], S["v_s_mps"], S["f_s_true_N"]
        np.testing.assert_allclose(f, np.where(x > 0.02, 2000.0 * (x - 0.02) + 5.0 * v, 0.0), atol=1e-12)
    else:
        noise = S["f_s_N"] - S["f_s_true_N"]
        assert 0.003 < np.std(noise) < 0.007 and m["contact_fraction"] == 1.0
        assert np.all(np.abs(S["x_s_meas_m"] - S["x_s_m"]) <= 0.5e-5 + 1e-15)
        assert "/run/estimator/theta_true" in rec.series
    for path in ("/slave/environment/force", "/slave/environment/contact", "/slave/sensor/position",
                 "/run/environment/position"):
        assert len(rec.series[path]["@time_ns"]) > 0, path
    p = subprocess.run([*command(), "report", str(save)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "contact " in p.stdout and "peak impulse" in p.stdout, p.stderr


#: the colour of the first master series (v_cmd in Fig. 6 a, tdpc_net.io.entities._PALETTES)
MASTER_BLUE = np.array((31, 119, 180))


def _blue_mask(png: bytes) -> np.ndarray:
    """Pixels of the screenshot within 12 of the first master series' colour: the Fig. 6 lines drawn."""
    import io

    from PIL import Image
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    return np.all(np.abs(rgb - MASTER_BLUE) <= 12, axis=-1)


def test_the_web_viewer_draws_fig_6_during_the_run_in_a_real_browser(demo, tmp_path):
    import shutil
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("Debian's chromium is missing (apt-get install chromium): the browser test needs a browser")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is missing (pip install -e '.[test]')")
    # the run is stopped once the figure has changed; its length is only how long the browser may
    # take: under chromium's software rasteriser one screenshot here takes 3–13 s
    duration_s = 60
    d = demo("--web", "--duration", str(duration_s), "--json")
    found = d.wait_line(r"web viewer: (\S+) \(pid (\d+)\)", timeout=60)
    url, viewer_pid = found.group(1), int(found.group(2))
    t0 = int(d.wait_line(r"^running: t0 = (\d+) ns", timeout=60).group(1))
    before_end_ns = t0 + (duration_s - 1) * 1_000_000_000
    try:
        with sync_api.sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, headless=True,
                                         args=["--enable-unsafe-swiftshader", "--use-angle=swiftshader"])
            try:
                # a screenshot's cost grows with its pixels: 1400 × 900 took ~3.5 s each, this ~2.2 s
                page = browser.new_page(viewport={"width": 1100, "height": 700})
                page.goto(url)

                def screenshot_until(done, what: str) -> np.ndarray:
                    """Screenshots until ``done(mask)``, while the run goes on."""
                    while time.time_ns() < before_end_ns:
                        mask = _blue_mask(page.screenshot())
                        if done(mask):
                            return mask
                    pytest.fail(f"Fig. 6 {what} before the run's end")
                first = screenshot_until(lambda m: m.sum() > 200, "was not drawn")
                # the lines move as the run goes on: new samples, a time axis that rescales
                screenshot_until(lambda m: np.sum(m != first) > 200, "did not change")
            finally:
                browser.close()
        os.killpg(d.proc.pid, signal.SIGINT)             # a --web demo serves until Ctrl-C
        rc, out = d.finish(timeout=60)
        m = json.loads(out)
        assert m.get("stable"), {k: m.get(k) for k in ("error", "events", "stopped_early")}
        assert m["live_lag_s"]["polls"] >= 20 and m["live_lag_s"]["oldest"]["p50"] < 2.0
    finally:
        if not gone(viewer_pid):
            os.kill(viewer_pid, signal.SIGKILL)


def test_rt_puts_each_process_s_pacing_thread_under_real_time_scheduling_where_permitted(demo, tmp_path):
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError as exc:
        pytest.skip(f"real-time scheduling is not permitted here: {exc}")
    d = demo("--duration", "3", "--rt", "--json", "--out", str(tmp_path / "run"))
    rc, out = d.finish(timeout=60)
    assert rc == 0 and json.loads(out)["stable"], "\n".join(d.lines)
    for role in ("master", "slave", "relay"):
        report = json.loads((tmp_path / "run" / f"{role}.json").read_text())
        assert report["scheduling"]["policy"] == "fifo" and report["scheduling"]["memory_locked"], role
        assert report["scheduling"]["background_threads_batch"] >= 4, role      # Zenoh's, not under FIFO
