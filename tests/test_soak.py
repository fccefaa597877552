"""``tdpc-net soak`` as users run it: real demos one after another, a report, an exit status."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tdpc_net.io import readback
from tdpc_net.runtime.child import command

#: real processes over real Zenoh (tests/conftest.py); the offline tests here are fast
realtime = pytest.mark.realtime

RERUN = str(Path(sys.executable).parent / "rerun")


def soak(*args, timeout=600):
    return subprocess.run([*command(), "soak", *args],
                          capture_output=True, text=True, timeout=timeout, start_new_session=True)


@realtime
def test_a_short_soak_passes_and_reports_every_run(tmp_path):
    p = soak("--profile", "zero", "lossy", "--duration", "5", "--out", str(tmp_path))
    assert p.returncode == 0, p.stdout + p.stderr
    report = json.loads((tmp_path / "report.json").read_text())
    assert [r["profile"] for r in report["runs"]] == ["zero", "lossy"]
    for r in report["runs"]:
        assert r["passed"] and all(c["ok"] for c in r["checks"].values()), r["checks"]
        v = subprocess.run([RERUN, "rrd", "verify", r["recording"]], capture_output=True, text=True, timeout=120)
        assert v.returncode == 0, v.stderr
        rec = readback.read(r["recording"])                  # Rerun's own reader
        assert rec.json("/run/summary")["profile"] == r["profile"]
        # the viewer tells the soak's recordings apart by name, and shows what each is
        assert rec.name == f"{r['profile']} · ptdpc-anchored · 10 ms"
        assert rec.properties["run"] == {"scenario": "paper", "profile": r["profile"], "controller": "ptdpc-anchored",
                                         "dt_s": 0.01, "duration_s": 5.0,
                                         "verdict": "stable and passive, every message accounted",
                                         "slave_plant": "model", "slave_robot": "model"}
        assert rec.documents["/run/summary.md"].startswith("```\ncontroller      ptdpc-anchored")
    md = (tmp_path / "report.md").read_text()
    assert md.count("| pass |") == 2 and md == p.stdout


@realtime
def test_an_unstable_run_fails_the_soak_and_says_why(tmp_path):
    # no controller under the paper's 0.2/0.3 s delays: the network generates energy (Fig. 4)
    p = soak("--profile", "paper", "--controller", "none", "--duration", "6", "--out", str(tmp_path))
    assert p.returncode == 1
    run = json.loads((tmp_path / "report.json").read_text())["runs"][0]
    assert not run["passed"]
    failed = {k for k, c in run["checks"].items() if not c["ok"]}
    # timing is the machine's (a stall of this VM fails it in a 6 s run); every other check is the software's
    assert "passive" in failed and failed <= {"passive", "stable", "timing"}
    assert "| FAIL |" in (tmp_path / "report.md").read_text()


def test_a_bad_profile_stops_the_soak_before_any_run(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[forward]\nloss_pct = 150\n[backward]\n")
    p = soak("--profile", "zero", str(bad), "--duration", "5", "--out", str(tmp_path / "out"))
    assert p.returncode == 2 and "bad.toml" in p.stderr and "loss_pct" in p.stderr
    assert not list((tmp_path / "out").glob("*.rrd"))


@realtime
def test_ctrl_c_stops_the_current_run_and_still_leaves_a_report(tmp_path):
    import os
    import signal
    import threading
    import time

    proc = subprocess.Popen([*command(), "soak", "--profile", "zero", "jitter",
                             "--duration", "30", "--out", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        log = tmp_path / "zero-ptdpc-anchored.log"
        deadline = time.monotonic() + 60
        while not (log.exists() and "running:" in log.read_text()):      # the first demo is running
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            threading.Event().wait(0.1)
        os.killpg(proc.pid, signal.SIGINT)                                 # Ctrl-C on the terminal
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 1
        report = json.loads((tmp_path / "report.json").read_text())
        assert report["stopped"] and [r["profile"] for r in report["runs"]] == ["zero"]
        assert not report["runs"][0]["passed"]                             # stopped early
        v = subprocess.run([RERUN, "rrd", "verify", report["runs"][0]["recording"]],
                           capture_output=True, text=True, timeout=120)
        assert v.returncode == 0, v.stderr
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def test_jitter_that_drove_the_paper_s_observer_off_the_measured_energy_leaves_the_default_passive(tmp_path):
    """The 10 ms normal jitter of seed 7, offline: the profile that was a known limit of ptdpc-deriv (20 s here)."""
    from tdpc_net.analysis.verdict import Bounds
    jitter = tmp_path / "jitter7.toml"
    text = (Path(__file__).resolve().parent.parent / "netem_profiles" / "jitter.toml").read_text()
    jitter.write_text(text.replace("seed = 1", "seed = 7"))
    runs = {}
    for controller in ("ptdpc-deriv", "ptdpc-anchored"):
        p = subprocess.run([*command(), "simulate", "--profile", str(jitter), "--controller", controller,
                            "--duration", "20", "--json"], capture_output=True, text=True, timeout=300)
        runs[controller] = json.loads(p.stdout)
    paper, anchored = runs["ptdpc-deriv"], runs["ptdpc-anchored"]
    assert paper["stable"] and paper["min_W_J"] > -1e-3                 # its observer sees a passive network
    assert paper["min_W_true_J"] < Bounds().passive_bound_J(paper["E_in_m_J"])   # the measured energy does not hold
    assert anchored["stable"] and anchored["passive"]
    assert anchored["min_W_true_J"] >= -1e-3 and anchored["min_W_true_J"] >= Bounds().passive_bound_J(anchored["E_in_m_J"])


def test_a_known_limit_is_reported_as_such_and_does_not_fail_the_soak():
    from tdpc_net.runtime.soak import markdown
    row = {"profile": "jitter", "controller": "ptdpc-deriv", "passed": False, "as_expected": True,
           "known_failures": {"passive": "prediction errs under jitter"}, "min_W_true_J": -0.04,
           "rms_track_mps": 0.05, "checks": {"passive": {"ok": False, "why": "min W_true -0.0400 J"}},
           "summary": {}}
    md = markdown([row])
    assert "| FAIL (known) |" in md and "jitter × ptdpc-deriv, passive (known): prediction errs under jitter" in md


@realtime
def test_the_report_folder_is_made_and_the_progress_line_fits_80_columns(tmp_path):
    """In a pseudo-terminal of 80 columns, every rewrite of the progress line is < 80 characters."""
    import fcntl
    import os
    import pty
    import struct
    import termios
    import threading

    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    report = tmp_path / "new" / "deeper" / "report.md"
    proc = subprocess.Popen([*command(), "soak", "--profile", "zero", "--duration", "3", "--out",
                             str(tmp_path / "runs"), "--report", str(report)],
                            stdout=subprocess.PIPE, stderr=follower, stdin=subprocess.DEVNULL, env=env,
                            start_new_session=True)
    os.close(follower)
    chunks: list[bytes] = []

    def read():
        while True:
            try:
                data = os.read(leader, 4096)
            except OSError:                  # EIO: the last writer closed the terminal
                return
            if not data:
                return
            chunks.append(data)
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        out, _ = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 9)
            proc.wait()
    reader.join(timeout=10)
    os.close(leader)
    # judged (0 pass, 1 fail: a 3 s run on a loaded machine may miss its start-up deadlines);
    # what this test is about is the report's folder and the width of the progress line
    assert proc.returncode in (0, 1), b"".join(chunks).decode(errors="replace")
    assert report.is_file() and report.with_suffix(".json").is_file() and out.decode() == report.read_text()
    text = b"".join(chunks).decode()
    # every progress update starts with carriage return + erase-line and ends where the next begins; the
    # line's clear is the same sequence followed by a log line (which ends in a new line and may wrap)
    shown = [part for part in text.split("\r\x1b[K")[1:] if part and "\n" not in part]
    assert any("zero ptdpc-anchored" in u and "min W_true" in u for u in shown), text
    assert any(u.endswith("…") for u in shown)          # the full line is longer than 80 columns: cut
    assert all(len(u) <= 79 for u in shown), [u for u in shown if len(u) > 79]
