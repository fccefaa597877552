"""``tdpc-net soak``: every profile × controller as a real-time demo, one after another, judged.

Each run is ``tdpc-net demo --json --save <out>/<profile>-<controller>.rrd`` as a
child process; its summary is judged by :func:`tdpc_net.analysis.verdict.judge`.  The
report — one row per run — is written as Markdown and JSON after every run, so
that a stopped soak still leaves one; the exit status is 1 when any run failed a
check that is not a known limit of its profile and controller
(:data:`tdpc_net.analysis.verdict.KNOWN_LIMITS`; the report names those and why).
Progress goes to stderr: one line rewritten in place on a terminal (run,
profile, controller, run time, the lowest W_true so far from the demo's
``--status`` file, soak time elapsed and left), the same as a plain line every
30 s otherwise.  SIGINT/SIGTERM stop the current demo (it still records and reports)
and end the soak.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tdpc_net import profiles
from tdpc_net.scenario import Scenario, check_history
from tdpc_net.analysis.verdict import Bounds, judge, known_limits

from . import exit_status, runfiles, signals
from .child import command
from .outputs import output_file, output_folder
from .progress import ProgressLine
from .verbosity import NORMAL, argv as verbosity_argv

log = logging.getLogger("tdpc_net.soak")

#: how long a demo may take beyond its duration (start-up, recording, summary)
OVERHEAD_S = 60.0


#: off a terminal, a plain progress line this often
PLAIN_EVERY_S = 30.0


def _live(status: Path) -> tuple[float, float | None]:
    """(run time, lowest W_true so far) from the demo's ``--status`` file; (0, None) before it."""
    try:
        st = json.loads(status.read_text(encoding="utf-8"))
        return float(st["t_s"]), float(st["min_W_true_J"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0.0, None


@dataclass(frozen=True)
class Plan:
    """What every demo of a soak (or of ``compare --realtime``) shares."""

    duration_s: float
    #: the demo arguments after profile and controller: the scenario flags, the verbosity
    demo_args: tuple[str, ...]
    progress: ProgressLine
    t0: float
    total_s: float


def demo_args(args: argparse.Namespace, scenario: Scenario) -> tuple[str, ...]:
    """The scenario as the demos are given it: file, overrides, ΔT and the resolved duration."""
    out = ["--duration", repr(scenario.timing.duration_s), "--dt", repr(scenario.timing.dt_s)]
    if args.scenario:
        out += ["--scenario", str(args.scenario)]
    for s in args.set:
        out += ["--set", s]
    return tuple(out + verbosity_argv(args.log_level))


def plan(args: argparse.Namespace, scenario: Scenario, n_runs: int) -> Plan:
    return Plan(duration_s=scenario.timing.duration_s, demo_args=demo_args(args, scenario),
                progress=ProgressLine(plain_every_s=PLAIN_EVERY_S, enabled=args.log_level <= NORMAL),
                t0=time.monotonic(), total_s=n_runs * (scenario.timing.duration_s + 8))


def run_one(profile: str, controller: str, plan: Plan, save: Path, stop: threading.Event,
            label: str) -> dict[str, Any]:
    """One demo as a child process; its summary (or an error)."""
    status = save.with_suffix(".status.json")
    cmd = [*command(), "demo", "--profile", profile, "--controller", controller, "--json", "--save", str(save),
           "--status", str(status), *plan.demo_args]
    log_path, result = save.with_suffix(".log"), save.with_suffix(".json")
    with open(log_path, "w", encoding="utf-8") as err, open(result, "w", encoding="utf-8") as res:
        proc = subprocess.Popen(cmd, stdout=res, stderr=err, stdin=subprocess.DEVNULL)
        deadline = time.monotonic() + plan.duration_s + OVERHEAD_S
        signalled = False
        while proc.poll() is None:
            if (stop.is_set() or time.monotonic() > deadline) and not signalled:
                proc.send_signal(signal.SIGTERM)           # the demo stops, records, reports
                signalled = True
            if plan.progress.due():
                t_run, min_w = _live(status)
                elapsed = time.monotonic() - plan.t0
                done = min(int(20 * elapsed / plan.total_s), 20) if plan.total_s > 0 else 0
                plan.progress.show(
                    f"[{'#' * done}{'.' * (20 - done)}] {label} {Path(profile).stem} {controller}: "
                    f"run {t_run:4.0f} / {plan.duration_s:g} s, "
                    f"min W_true {'—' if min_w is None else f'{min_w:+.4f} J'}; soak {elapsed / 60:.1f} min, "
                    f"~{max(plan.total_s - elapsed, 0) / 60:.1f} min left")
            try:
                proc.wait(timeout=0.25)
            except subprocess.TimeoutExpired:
                pass
    plan.progress.clear()
    status.unlink(missing_ok=True)
    out = result.read_text(encoding="utf-8")
    try:
        summary = json.loads(out)
    except ValueError:
        summary = {"error": f"demo exited with status {proc.returncode} and no summary (see {log_path})"}
    summary["demo_exit_status"] = proc.returncode
    return summary


def _row(profile: str, controller: str, summary: dict[str, Any], verdict: dict[str, Any],
         save: Path) -> dict[str, Any]:
    return {"profile": profile, "controller": controller, "passed": verdict["passed"],
            "as_expected": verdict["as_expected"], "known_failures": verdict["known"],
            "checks": {k: {"ok": ok, "why": why} for k, (ok, why) in verdict["checks"].items()},
            "min_W_true_J": summary.get("min_W_true_J"), "min_E_cont_J": summary.get("min_E_cont_J"),
            "rms_track_mps": summary.get("rms_track_mps"),
            "duration_s": summary.get("duration_s"), "recording": str(save), "summary": summary}


def markdown(rows: list[dict[str, Any]]) -> str:
    """The report's table: a row per run, its main figures, the failed checks named."""
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    def num(x: Any, fmt: str) -> str:
        return "—" if x is None else format(x, fmt)

    lines = ["| profile | controller | verdict | min W_true J | min E_cont J | rms tracking m/s | messages sent → "
             "received (fwd; bwd) | missed ticks (m/s) | RSS growth MiB/h (m/s/r/launcher) | failed checks |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        s = r["summary"]
        failed = cell("; ".join(f"{k}: {c['why']}" for k, c in r["checks"].items() if not c["ok"]) or "—")
        dirs = s.get("network_directions") or {}
        msgs = "; ".join(f"{d['sent']} → {d['received']}" for d in dirs.values()) or "—"
        t = s.get("timing") or {}
        missed = "/".join(num((t.get(role) or {}).get("missed_deadlines"), "d") for role in ("master", "slave"))
        mem = s.get("memory") or {}
        rss = "/".join(num((mem.get(role) or {}).get("growth_mib_per_h"), "+.0f") for role in ("master", "slave", "relay", "launcher"))
        verdict = "pass" if r["passed"] else "FAIL (known)" if r["as_expected"] else "FAIL"
        lines.append(f"| {r['profile']} | {r['controller']} | {verdict} | "
                     f"{num(r['min_W_true_J'], '.4f')} | {num(r.get('min_E_cont_J'), '.4f')} | "
                     f"{num(r['rms_track_mps'], '.4f')} | {msgs} | {missed} | "
                     f"{rss} | {failed} |")
    notes = [f"* {r['profile']} × {r['controller']}, {check} (known): {why}"
             for r in rows for check, why in r.get("known_failures", {}).items()]
    return "\n".join(lines + ([""] + notes if notes else [])) + "\n"


def run(args: argparse.Namespace, scenario: Scenario) -> int:
    names = args.profile or profiles.shipped()
    for name in names:                                 # a bad profile stops the soak before it starts
        check_history(scenario, profiles.max_round_trip_ticks(profiles.load(name), scenario.dt_ns))
    controllers = args.controller
    out = output_folder(args.out or Path("soak") / time.strftime("%Y%m%d-%H%M%S"), "--out")
    report = output_file(args.report or out / "report.md", "--report")
    bounds = Bounds()
    stop = threading.Event()
    signals.install_stop_handlers(stop)
    runs = [(p, c) for p in names for c in controllers]
    how = plan(args, scenario, len(runs))
    rows: list[dict[str, Any]] = []
    for i, (prof, ctrl) in enumerate(runs, 1):
        if stop.is_set():
            break
        label = f"[{i}/{len(runs)}]"
        save = out / f"{Path(prof).stem}-{ctrl}.rrd"
        summary = run_one(prof, ctrl, how, save, stop, label)
        verdict = judge(summary, bounds, known_limits(Path(prof).stem, ctrl))
        rows.append(_row(Path(prof).stem, ctrl, summary, verdict, save))
        word = "pass" if verdict["passed"] else "FAIL (known)" if verdict["as_expected"] else "FAIL"
        log.info(f"{label} {Path(prof).stem} {ctrl}: {word}"
                 + "".join(f"; {k}: {why}" for k, (ok, why) in verdict["checks"].items() if not ok))
        write_report(report, rows, bounds, stop.is_set())
    if not rows:
        write_report(report, rows, bounds, stop.is_set())
    print(markdown(rows), end="")
    log.info(f"report: {report} and {report.with_suffix('.json')}")
    ok = bool(rows) and len(rows) == len(runs) and all(r["as_expected"] for r in rows)
    return exit_status.OK if ok else exit_status.FAILED


def write_report(report: Path, rows: list[dict[str, Any]], bounds: Bounds, stopped: bool) -> None:
    """report.md and report.json, rewritten after every run."""
    report.write_text(markdown(rows), encoding="utf-8")
    report.with_suffix(".json").write_text(runfiles.dumps(
        {"bounds": bounds.__dict__, "stopped": stopped, "runs": rows}), encoding="utf-8")
