"""Faults with real processes over real Zenoh: kill (SIGKILL), freeze (SIGSTOP) and restart.

What each test checks is docs/faults.md: the survivors see the peer gone
through liveliness (a killed one at once, a frozen one within the lease), go to
the safe state of docs/design.md §2.2 and record it, resume when the peer is back, the
observer books no energy that did not flow, and the launcher says what
happened.  Every test stops what it started (the demo fixture kills the
launcher's process group).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

from tdpc_net.runtime.transport import LEASE_MS
from tdpc_net.analysis.verdict import Bounds
from realrun import verified
from tdpc_net.io import readback, spool
from tdpc_net.runtime.child import command

pytestmark = pytest.mark.realtime      # real processes over real Zenoh (tests/conftest.py)

DT_NS = 10_000_000
#: a fault's run: the fault at FAULT_S, and the time after it to restart and resume (10 ms ticks)
RUN_S, FAULT_S = 10, 3.0
LAST_TICK = RUN_S * 1_000_000_000 // DT_NS - 1


def at(grid_t0: int, t_s: float) -> None:
    """Wait until ``t_s`` into the run (a deadline on the realtime clock)."""
    threading.Event().wait(max(grid_t0 + int(t_s * 1e9) - time.time_ns(), 0) / 1e9)


def safe_spans(tick: np.ndarray, safe: np.ndarray) -> list[tuple[int, int]]:
    """[first, last] tick of every run of consecutive safe ticks."""
    on = np.flatnonzero(np.diff(np.r_[0, (safe > 0).astype(int), 0]))
    return [(int(tick[a]), int(tick[b - 1])) for a, b in zip(on[::2], on[1::2])]


def master_cols(rec) -> dict:
    cols = rec.columns("master")
    cols["n"] = rec.series["/master/velocity"]["@tick"]
    return cols


def slave_cols(rec) -> dict:
    cols = rec.columns("slave")
    cols["m"] = rec.series["/slave/velocity"]["@tick"]
    return cols


def start(demo, tmp_path, duration: float, *extra: str):
    save = tmp_path / "run.rrd"
    d = demo("--duration", str(duration), "--json", "--save", str(save), "--out", str(tmp_path / "out"), *extra)
    t0 = int(d.wait_line(r"^running: t0 = (\d+) ns").group(1))
    return d, t0, save


def signal_at(d, grid_t0: int, t_s: float, role: str, sig: int) -> tuple[int, float]:
    """Send ``sig`` to the run's ``role`` at ``t_s`` into the run: (its pid, the tick it happened at)."""
    at(grid_t0, t_s)
    pid = d.child_pids()[role]
    os.kill(pid, sig)
    return pid, (time.time_ns() - grid_t0) / DT_NS


def assert_safe_books_nothing(m: dict, span: tuple[int, int], controller: str = "ptdpc-anchored") -> None:
    """Over a safe span the master displays no force and books no new energy.

    The TDPN's W⁺ = E_in,s − E_out,m may still rise: backward packets sent before
    the fault bring the slave's input energy in, and the master takes nothing out.
    A predictive observer moves only on a tick a report arrives: the anchored one
    re-anchors on it, the paper's rebooks a slot the slave held another command for.
    """
    sel = (m["n"] >= span[0]) & (m["n"] <= span[1])
    assert np.all(m["f_m_N"][sel] == 0.0) and np.all(m["f_pc_N"][sel] == 0.0)
    assert np.ptp(m["E_m_J"][sel]) == 0.0                   # nothing crosses the master port
    if controller == "tdpn":
        assert np.ptp(m["E_out_m_J"][sel]) == 0.0 and np.all(np.diff(m["W_plus_J"][sel]) >= 0.0)
    else:
        # moved by the reports still arriving, and by nothing else
        moved = np.diff(m["W_plus_J"][sel]) != 0.0
        assert np.all(np.diff(m["W_true_n"][sel])[moved] > 0)


@pytest.mark.parametrize("controller", ["ptdpc-anchored", "ptdpc-deriv", "tdpn"])
def test_a_killed_slave_is_seen_at_once_restarted_and_the_energy_account_goes_on(demo, tmp_path, controller):
    d, t0, save = start(demo, tmp_path, RUN_S, "--controller", controller)
    _, kill_tick = signal_at(d, t0, FAULT_S, "slave", signal.SIGKILL)
    rc, out = d.finish(timeout=60)
    summary = json.loads(out)
    events = " ".join(summary["events"])
    assert "fault: slave exited with signal 9" in events and "slave restarted as pid" in events
    assert "fault: slave back (liveliness)" in events
    assert rc == 1                                   # a run with a fault is not a clean run
    rec = verified(save)
    m, s = master_cols(rec), slave_cols(rec)
    spans = safe_spans(m["n"], m["safe"])
    assert len(spans) == 1
    first, last = spans[0]
    assert kill_tick <= first <= kill_tick + 10      # seen gone within 0.1 s (TCP closes at once)
    assert last < LAST_TICK                          # and the master resumed
    assert_safe_books_nothing(m, spans[0], controller)
    assert rec.json("/master/report")["core"]["slave_restarts"] == 1
    assert s["m"].max() == LAST_TICK and np.any(s["m"] > last)   # the new slave ran to the end
    # one energy account across the restart: W_true moves smoothly, the run stays passive
    assert np.max(np.abs(np.diff(m["W_true_J"]))) < 0.01
    assert summary["stable"]
    # passive on the measured energy, as before the fault; the paper's controller is not (−7.9 mJ at start-up)
    assert (summary["min_W_true_J"] >= Bounds().passive_bound_J(summary["E_in_m_J"])) == (controller != "ptdpc-deriv")
    if controller == "tdpn":
        # the new slave's input energy adds to the old one's, and it is budgeted with what the
        # master put in less what the old one took out: both observers stay at ≥ 0
        gap = int(np.flatnonzero(np.diff(s["m"]) > 1)[0])          # the killed process's last row
        new = np.arange(len(s["m"])) > gap
        assert s["E_in_s_J"][new][0] < s["E_in_s_J"][~new].max()     # the new process counts from 0
        # the master adds the new process's input energy to the old one's last report
        new_in = dict(zip(s["n"][new].tolist(), s["E_in_s_J"][new].tolist()))
        heard = np.isin(m["W_true_n"], list(new_in))
        added = m["E_in_s_rx_J"][heard] - [new_in[j] for j in m["W_true_n"][heard].tolist()]
        old_in = s["E_in_s_J"][~new]
        ulps_in = 8 * np.spacing(old_in[-1])             # a difference of sums: a few ulp of rounding
        assert heard.sum() > 500 and np.ptp(added) < 1e-12 and old_in[-3] - ulps_in <= added[0] <= old_in[-1] + ulps_in
        # every packet the new slave applied was budgeted with one base: the old one's output
        applied = s["applied_n"][new]
        ok = applied >= 0
        base = m["E_in_m_J"][applied[ok]] - s["E_in_m_rx_J"][new][ok]
        old_out = s["E_out_s_J"][~new]
        # its last report, not more; base is a difference of two sums, so it may round a few ulp below
        # the report it equals (CI once saw 0.005573126061250589 against 0.005573126061250591)
        ulps = 8 * np.spacing(old_out[-1])
        assert np.ptp(base) < 1e-12 and old_out[-3] - ulps <= base[0] <= old_out[-1] + ulps
        # what is left is the old process's last slot or two, which no packet reported
        assert summary["min_W_J"] >= -1e-4 and summary["min_W_true_J"] >= -(old_out[-1] - base[0]) - 1e-6


def test_a_killed_relay_stops_both_sides_safely_and_both_resume(demo, tmp_path):
    d, t0, save = start(demo, tmp_path, RUN_S)
    _, kill_tick = signal_at(d, t0, FAULT_S, "relay", signal.SIGKILL)
    rc, out = d.finish(timeout=60)
    events = " ".join(json.loads(out)["events"])
    assert "fault: relay exited with signal 9" in events and "relay restarted as pid" in events
    rec = verified(save)
    m, s = master_cols(rec), slave_cols(rec)
    for tick, cols in ((m["n"], m), (s["m"], s)):
        spans = safe_spans(tick, cols["safe"])
        assert len(spans) == 1 and kill_tick <= spans[0][0] <= kill_tick + 10 and spans[0][1] < LAST_TICK
    assert_safe_books_nothing(m, safe_spans(m["n"], m["safe"])[0])
    first, last = safe_spans(s["m"], s["safe"])[0]
    sel = (s["m"] >= first) & (s["m"] <= last)
    assert np.all(s["v_sd_mps"][sel] == 0.0)         # the slave commands rest
    assert np.ptp(s["E_s_J"][sel]) == 0.0            # and its port does no work
    assert abs(s["v_s_mps"][s["m"] == last][0]) < 0.01 or last - first < 100   # at rest if it lasted 1 s
    assert len(rec.series["/relay/fwd/delay"]["applied_delay_s"]) > 0
    assert rec.json("/relay/report")["joined_late_s"] > FAULT_S   # the restarted relay's report
    # the fault, the restart and both safe states are events on the timelines, where they happened
    by_text = {e["text"].split(" at ")[0]: e for e in rec.events}
    killed = by_text["fault: relay exited with signal 9"]
    assert killed["level"] == "WARN" and abs(killed["time_ns"] / DT_NS - kill_tick) < 100   # within 1 s
    assert killed["wall_ns"] == t0 + killed["time_ns"]
    assert any(e["text"].startswith("fault: relay restarted as pid") for e in rec.events)
    for role, tick, cols in (("master", "n", m), ("slave", "m", s)):
        first = safe_spans(cols[tick], cols["safe"])[0][0]
        entered = by_text[f"{role}: safe state entered"]
        assert entered["time_ns"] == first * DT_NS and entered["level"] == "WARN"
        assert f"{role}: safe state left" in by_text


def test_a_frozen_slave_is_seen_gone_within_the_lease_and_the_run_resumes(demo, tmp_path):
    d, t0, save = start(demo, tmp_path, RUN_S)
    pid, stop_tick = signal_at(d, t0, FAULT_S, "slave", signal.SIGSTOP)
    try:
        at(t0, FAULT_S + 3.0)
    finally:
        os.kill(pid, signal.SIGCONT)
    rc, out = d.finish(timeout=60)
    summary = json.loads(out)
    events = " ".join(summary["events"])
    assert "fault: slave lost (liveliness)" in events and "fault: slave back (liveliness)" in events
    assert "exited" not in events                    # frozen, not dead: nobody restarted
    rec = verified(save)
    m, s = master_cols(rec), slave_cols(rec)
    spans = safe_spans(m["n"], m["safe"])
    assert len(spans) == 1
    first, last = spans[0]
    lease_ticks = LEASE_MS * 1_000_000 / DT_NS
    assert stop_tick + 0.3 * lease_ticks <= first <= stop_tick + 1.5 * lease_ticks   # the lease, not at once
    assert last < LAST_TICK
    assert_safe_books_nothing(m, spans[0])
    frozen = (s["m"] > stop_tick + 5) & (s["m"] < (FAULT_S + 3.0) * 1e9 / DT_NS - 10)
    assert np.all(s["safe"][frozen] > 0) and np.all(s["v_sd_mps"][frozen] == 0.0)   # not held moving
    assert summary["stable"] and summary["min_W_true_J"] >= Bounds().passive_bound_J(summary["E_in_m_J"])


def test_a_killed_master_ends_the_run_with_a_clear_message_and_a_valid_recording(demo, tmp_path):
    d, t0, save = start(demo, tmp_path, 30)
    _, kill_tick = signal_at(d, t0, 3.0, "master", signal.SIGKILL)
    t_kill = time.monotonic()
    rc, out = d.finish(timeout=30)
    assert time.monotonic() - t_kill < 10            # ended, not left hanging until the 30 s
    assert rc == 1
    events = " ".join(json.loads(out)["events"])
    assert "fault: master exited with signal 9" in events
    assert "the run ends: master is gone and not restarted (the controller's state" in events
    s = slave_cols(verified(save))
    after = s["m"] > kill_tick + 5
    assert after.sum() >= 50 and np.all(s["safe"][after] > 0)   # a second in the safe state, then stopped
    assert abs(s["v_s_mps"][-1]) < 0.02                          # its arm at rest


def test_a_master_cannot_join_a_running_run(demo, tmp_path):
    d, t0, save = start(demo, tmp_path, 7)
    relay = d.child_endpoints()["relay"]
    session = d.wait_line(r"^demo (\S+):").group(1)
    at(t0, 0.2)                # the run has begun (a master up within the start margin would be its master)
    p = subprocess.run([*command(), "master", "--session", session,
                        "--connect", relay, "--out", str(tmp_path / "late"), "--no-rrd", "--start-timeout", "10"],
                       capture_output=True, text=True, timeout=40)
    assert p.returncode == 4, p.stderr
    report = json.loads((tmp_path / "late" / "master.json").read_text())
    assert "a master cannot join a running run" in report["error"]
    rc, out = d.finish(timeout=60)
    summary = json.loads(out)
    assert rc == 0 and summary["stable"]                  # the running one never noticed
    assert all(x["accounted"] and x["invalid"] == 0 for x in summary["network_directions"].values())


def gone_within(pids: list[int], timeout_s: float) -> float | None:
    """Seconds until every pid has exited (they are not our children: polled by signal 0), or None."""
    t = time.monotonic()
    while time.monotonic() - t < timeout_s:
        if not any(alive(p) for p in pids):
            return time.monotonic() - t
        threading.Event().wait(0.02)
    return None


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:             # a zombie (its parent, the launcher, is gone) is dead
        return f.read().rsplit(")", 1)[1].split()[0] != "Z"


def test_a_killed_launcher_s_children_end_their_run_and_report_rebuilds_it_from_the_spools(demo, tmp_path):
    d, t0, save = start(demo, tmp_path, 30)
    pids = d.child_pids()
    at(t0, 4.0)
    os.kill(d.proc.pid, signal.SIGKILL)              # the launcher only: its children run on, unwatched
    ended = gone_within(list(pids.values()), LEASE_MS / 1e3 + 2.0)
    assert ended is not None, "the children ran on after the launcher was killed"
    d.finish(timeout=10)
    readback.read(save)                              # the launcher's own file, cut by the kill, still reads
    save.unlink()                                     # (without its footer, which rerun rrd verify wants)
    out = tmp_path / "out"
    for role in pids:                                # each spool complete, with its report
        reader = spool.SpoolReader(out / f"{role}.spool")
        frames = reader.read_new()
        reader.finish()
        assert reader.error is None
        report = json.loads(next(f["text"] for f in reversed(frames) if f.get("path") == f"/{role}/report"))
        assert report["stopped_early"] and report["launcher_lost_wall_ns"] > t0 + 4e9
    p = subprocess.run([*command(), "report", "--spools", str(out), "--json"], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary["stopped_early"] and summary["realtime"] and "error" not in summary
    assert any("rebuilt from the spools" in e for e in summary["events"])
    assert all(x["accounted"] for x in summary["network_directions"].values())
    rebuilt = verified(out / "run.rrd")
    ticks = len(rebuilt.columns("master")["v_m_mps"])
    assert 350 <= ticks <= 600                        # 4 s and the lease, at 10 ms
    assert rebuilt.name == "paper · ptdpc-anchored · 10 ms" and rebuilt.json("/run/summary")["stopped_early"]
    again = subprocess.run([*command(), "report", str(out / "run.rrd"), "--json"], capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    summary.pop("recording")
    assert json.loads(again.stdout) == summary


def test_a_killed_slave_s_messages_are_accounted_per_incarnation(demo, tmp_path):
    d, t0, save = start(demo, tmp_path, RUN_S)
    signal_at(d, t0, FAULT_S, "slave", signal.SIGKILL)
    rc, out = d.finish(timeout=60)
    summary = json.loads(out)
    assert rc == 1 and "slave restarted as pid" in " ".join(summary["events"])
    fwd, bwd = summary["network_directions"]["fwd"], summary["network_directions"]["bwd"]
    assert fwd["accounted"] and bwd["accounted"], (fwd, bwd)
    assert [r["process"] for r in fwd["incarnations"]] == ["master.0", "slave.0", "slave.1"]
    assert [r["process"] for r in bwd["incarnations"]] == ["slave.0", "slave.1", "master.0"]
    who = {r["process"]: r for r in bwd["incarnations"]}
    assert who["slave.0"]["counted_by"] == "its last record" and who["slave.1"]["counted_by"] == "its report"
    # the dead slave's messages: the relay's count of its identity stands for what it sent
    assert who["slave.0"]["relay_received"] >= who["slave.0"]["sent"] - bwd["died_with"]["slave.0"]["sent_never_at_relay"]
    assert bwd["sent"] - bwd["died_with"]["slave.0"]["sent_never_at_relay"] == bwd["relay_received"]
    # what the relay delivered to it after its last record, or while no slave ran, died with it: the
    # master sends nothing in the safe state, so that is what was in flight (~0.2 s at 10 ms)
    lost = fwd["died_with"]["slave.0"]["delivered_after_its_last_record"]
    assert 0 < fwd["uncounted_at_receivers"] <= lost
    again = subprocess.run([*command(), "report", str(save), "--json"], capture_output=True, text=True, timeout=60)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["network_directions"] == summary["network_directions"]
