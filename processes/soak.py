"""``tdpc-net soak``: every profile × controller as a real-time demo, one after another, judged.

Each run is ``tdpc-net demo --json --save <out>/<profile>-<controller>.rrd`` as a
child process; its summary is judged by :func:`tdpc_net.verdict.judge`.  The
report — one row per run — is written as Markdown and JSON after every run, so
that a stopped soak still leaves one; the exit status is 1 when any run failed a
check that is not a known limit of its profile and controller
(:data:`tdpc_net.verdict.KNOWN_LIMITS`; the report names those and why).
Progress goes to stderr: one line rewritten in place on a terminal (run,
profile, controller, run time, the lowest W_true so far from the demo's
``--status`` file, soak time elapsed and left), the same as a plain line every
30 s otherwise.  SIGINT/SIGTERM stop the current demo (it still records and reports)
and end the soak.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Sequence

from tdpc_net import profiles
from tdpc_net.verdict import Bounds, judge, known_limits

from . import common

#: how long a demo may take beyond its duration (start-up, recording, summary)
OVERHEAD_S = 60.0


#: off a terminal, a plain progress line this often
PLAIN_EVERY_S = 30.0


def _progress(text: str, tty: bool) -> None:
    if tty:
        print(f"\r\x1b[K{text}", end="", file=sys.stderr, flush=True)
    else:
        print(text, file=sys.stderr, flush=True)


def _live(status: Path) -> tuple[float, float | None]:
    """(run time, lowest W_true so far) from the demo's ``--status`` file; (0, None) before it."""
    try:
        st = json.loads(status.read_text(encoding="utf-8"))
        return float(st["t_s"]), float(st["min_W_true_J"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0.0, None


def run_one(profile: str, controller: str, args: argparse.Namespace, save: Path,
            stop: threading.Event, label: str, t_soak0: float, total_s: float,
            extra: Sequence[str] = ()) -> dict[str, Any]:
    """One demo as a child process (``extra``: more demo arguments); its summary (or an error)."""
    status = save.with_suffix(".status.json")
    cmd = [sys.executable, "-m", "processes.cli", "demo", "--profile", profile, "--controller", controller,
           "--duration", repr(args.duration), "--json", "--save", str(save), "--status", str(status), *extra]
    if args.dt is not None:
        cmd += ["--dt", repr(args.dt)]
    log, result = save.with_suffix(".log"), save.with_suffix(".json")
    tty = sys.stderr.isatty()
    with open(log, "w", encoding="utf-8") as err, open(result, "w", encoding="utf-8") as res:
        proc = subprocess.Popen(cmd, stdout=res, stderr=err, stdin=subprocess.DEVNULL)
        t0 = time.monotonic()
        deadline = t0 + args.duration + OVERHEAD_S
        signalled = False
        next_plain = time.monotonic() + PLAIN_EVERY_S
        while proc.poll() is None:
            if (stop.is_set() or time.monotonic() > deadline) and not signalled:
                proc.send_signal(signal.SIGTERM)           # the demo stops, records, reports
                signalled = True
            if tty or time.monotonic() >= next_plain:
                t_run, min_w = _live(status)
                elapsed = time.monotonic() - t_soak0
                done = min(int(20 * elapsed / total_s), 20) if total_s > 0 else 0
                _progress(f"[{'#' * done}{'.' * (20 - done)}] {label} {profile} {controller}: "
                          f"run {t_run:4.0f} / {args.duration:g} s, "
                          f"min W_true {'—' if min_w is None else f'{min_w:+.4f} J'}; soak {elapsed / 60:.1f} min, "
                          f"~{max(total_s - elapsed, 0) / 60:.1f} min left", tty)
                next_plain = time.monotonic() + PLAIN_EVERY_S
            threading.Event().wait(0.25)
    if tty:
        _progress("", tty)
    status.unlink(missing_ok=True)
    out = result.read_text(encoding="utf-8")
    try:
        summary = json.loads(out)
    except ValueError:
        summary = {"error": f"demo exited with status {proc.returncode} and no summary (see {log})"}
    summary["demo_exit_status"] = proc.returncode
    return summary


def _row(profile: str, controller: str, summary: dict[str, Any], verdict: dict[str, Any],
         save: Path) -> dict[str, Any]:
    return {"profile": profile, "controller": controller, "passed": verdict["passed"],
            "as_expected": verdict["as_expected"], "known_failures": verdict["known"],
            "checks": {k: {"ok": ok, "why": why} for k, (ok, why) in verdict["checks"].items()},
            "min_W_true_J": summary.get("min_W_true_J"), "rms_track_mps": summary.get("rms_track_mps"),
            "duration_s": summary.get("duration_s"), "recording": str(save), "summary": summary}


def markdown(rows: list[dict[str, Any]]) -> str:
    """The report's table: a row per run, its main figures, the failed checks named."""
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    def num(x: Any, fmt: str) -> str:
        return "—" if x is None else format(x, fmt)

    lines = ["| profile | controller | verdict | min W_true J | rms tracking m/s | messages sent → received "
             "(fwd; bwd) | missed ticks (m/s) | RSS growth MiB/h (m/s/r) | failed checks |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        s = r["summary"]
        failed = cell("; ".join(f"{k}: {c['why']}" for k, c in r["checks"].items() if not c["ok"]) or "—")
        dirs = s.get("network_directions") or {}
        msgs = "; ".join(f"{d['sent']} → {d['received']}" for d in dirs.values()) or "—"
        t = s.get("timing") or {}
        missed = "/".join(num((t.get(role) or {}).get("missed_deadlines"), "d") for role in ("master", "slave"))
        mem = s.get("memory") or {}
        rss = "/".join(num((mem.get(role) or {}).get("growth_mib_per_h"), "+.0f") for role in ("master", "slave", "relay"))
        verdict = "pass" if r["passed"] else "FAIL (known)" if r["as_expected"] else "FAIL"
        lines.append(f"| {r['profile']} | {r['controller']} | {verdict} | "
                     f"{num(r['min_W_true_J'], '.4f')} | {num(r['rms_track_mps'], '.4f')} | {msgs} | {missed} | "
                     f"{rss} | {failed} |")
    notes = [f"* {r['profile']} × {r['controller']}, {check} (known): {why}"
             for r in rows for check, why in r.get("known_failures", {}).items()]
    return "\n".join(lines + ([""] + notes if notes else [])) + "\n"


def run(args: argparse.Namespace) -> int:
    names = args.profiles or profiles.shipped()
    for name in names:                                 # a bad profile stops the soak before it starts
        profiles.load(name)
    controllers = args.controller or ["ptdpc-deriv"]
    out = Path(args.out) if args.out else Path("soak") / time.strftime("%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    report = Path(args.report) if args.report else out / "report.md"
    bounds = Bounds()
    stop = threading.Event()
    common.install_stop_handlers(stop)
    runs = [(p, c) for p in names for c in controllers]
    total_s = len(runs) * (args.duration + 8)
    rows: list[dict[str, Any]] = []
    t_soak0 = time.monotonic()
    for i, (prof, ctrl) in enumerate(runs, 1):
        if stop.is_set():
            break
        label = f"[{i}/{len(runs)}]"
        save = out / f"{Path(prof).stem}-{ctrl}.rrd"
        summary = run_one(prof, ctrl, args, save, stop, label, t_soak0, total_s)
        verdict = judge(summary, bounds, known_limits(Path(prof).stem, ctrl))
        rows.append(_row(Path(prof).stem, ctrl, summary, verdict, save))
        word = "pass" if verdict["passed"] else "FAIL (known)" if verdict["as_expected"] else "FAIL"
        print(f"{label} {Path(prof).stem} {ctrl}: {word}"
              + "".join(f"; {k}: {why}" for k, (ok, why) in verdict["checks"].items() if not ok),
              file=sys.stderr, flush=True)
        report.write_text(markdown(rows), encoding="utf-8")
        report.with_suffix(".json").write_text(common.dumps(
            {"bounds": bounds.__dict__, "stopped": stop.is_set(), "runs": rows}), encoding="utf-8")
    if not rows:
        report.write_text(markdown(rows), encoding="utf-8")
    print(markdown(rows), end="")
    print(f"report: {report} and {report.with_suffix('.json')}", file=sys.stderr)
    ok = bool(rows) and len(rows) == len(runs) and all(r["as_expected"] for r in rows)
    return 0 if ok else 1
