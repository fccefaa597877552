"""``tdpc-net demo``: master, slave and relay as three child processes, one run.

Topology: every process is a Zenoh peer listening on its own free port of
127.0.0.1.  Master and slave connect to the relay — the only process they
exchange data with — and the launcher connects to all three for liveliness
and control.  A peer does not forward between two peers connected only
through it, and none needs to here: every pair that talks has its own link,
and no router sits in the data path (at 1 kHz a router hop cost ~12 % of a
core).  Multicast scouting is off everywhere.

Sequence: validate scenario and profile (a bad one stops here) → open the
launcher's session → spawn the children → wait for their liveliness tokens → publish
``start`` with a grid start ``t0`` a moment ahead → wait for the children to
finish → read their outputs → one summary, with the metric names of
``tdpc-net simulate --json``.  SIGINT/SIGTERM at any moment: the children are
sent SIGTERM, given a second, then killed; the partial run is still reported.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from tdpc_net import metrics, profiles, wire
from tdpc_net.scenario import Scenario, check_history
from tdpc_net.simulator import SimResult

from . import common

START_MARGIN_S = 0.5
STOP_GRACE_S = 1.0
WATCHDOG_S = 15.0


def free_ports(n: int) -> list[int]:
    """n distinct free TCP ports of 127.0.0.1 (held open together while chosen)."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_STREAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def child_command(role: str, args: argparse.Namespace, session: str, endpoints: dict[str, str],
                  out: Path) -> list[str]:
    cmd = [sys.executable, "-m", "processes.cli", role, "--session", session,
           "--listen", endpoints[role], "--out", str(out), "--start-timeout", str(args.start_timeout)]
    if role != "relay":
        cmd += ["--connect", endpoints["relay"]]
    if role == "relay":
        cmd += ["--profile", args.profile]
    else:
        if args.scenario:
            cmd += ["--scenario", str(args.scenario)]
        for s in args.set:
            cmd += ["--set", s]
        if args.controller:
            cmd += ["--controller", args.controller]
        if args.dt is not None:
            cmd += ["--dt", repr(args.dt)]
    return cmd


def _load(out: Path, role: str, session: str) -> tuple[dict[str, Any] | None, dict[str, np.ndarray] | None]:
    """A child's report and records, if it wrote them for this session."""
    try:
        report = json.loads((out / f"{role}.json").read_text())
    except (OSError, ValueError):
        return None, None
    if report.get("session") != session:
        return None, None
    try:
        with np.load(out / f"{role}.npz") as z:
            cols = {k: z[k] for k in z.files if not k.startswith("pacer_")}
    except (OSError, ValueError, zipfile.BadZipFile):
        cols = None
    return report, cols


def summarize(scenario: Scenario, profile: profiles.Profile, out: Path, playout_ticks: int,
              wall_s: float, events: list[str], session: str) -> dict[str, Any]:
    """The run's summary from the children's outputs (see module docstring)."""
    mrep, M = _load(out, "master", session)
    srep, S = _load(out, "slave", session)
    rrep, _ = _load(out, "relay", session)
    if not (mrep and srep and rrep and M is not None and S is not None and "core" in mrep
            and "core" in srep):
        missing = [r for r, rep in (("master", mrep), ("slave", srep), ("relay", rrep)) if not rep]
        return {"error": f"no output from {', '.join(missing) or 'a process'}", "events": events}
    rc = rrep.get("counts", {})
    dirs = {}
    for d, tx, rx in (("fwd", mrep, srep), ("bwd", srep, mrep)):
        c = rc.get(d, {})
        r = rx.get("rx", {})
        dirs[d] = {
            "sent": tx.get("sent", 0), "relay_received": c.get("received", 0),
            "relay_invalid": c.get("invalid", 0),
            "dropped_by_profile": c.get("dropped", 0), "duplicated": c.get("duplicated", 0),
            "reordered": c.get("reordered", 0), "corrupted": c.get("corrupted", 0),
            "delivered": c.get("delivered", 0), "in_flight_at_end": c.get("in_flight_at_end", 0),
            "out_of_order": c.get("out_of_order", 0),
            "received": r.get("received", 0), "duplicates_at_receiver": r.get("duplicates", 0),
            "invalid": r.get("invalid", 0),
        }
        x = dirs[d]
        # sender → relay → receiver; the receivers' CRC rejects every corrupted copy, and
        # anything else they find invalid came from outside the run (still counted)
        x["accounted"] = bool(
            x["sent"] == x["relay_received"]
            and x["relay_received"] - x["dropped_by_profile"] + x["duplicated"]
            == x["delivered"] + x["in_flight_at_end"]
            and x["received"] + x["duplicates_at_receiver"] == x["delivered"] - x["corrupted"]
            and r.get("invalid", 0) >= x["corrupted"])
    dirs["fwd"]["late_at_slave"] = srep["core"]["late"]
    dirs["fwd"]["missed_slots_at_slave"] = srep["core"]["missed"]
    dirs["bwd"]["stale_at_master"] = mrep["core"]["stale"]
    counts = {}
    for d in ("fwd", "bwd"):
        x = dirs[d]
        counts.update({f"{d}_sent": x["sent"], f"{d}_delivered": x["received"],
                       f"{d}_dropped": x["dropped_by_profile"], f"{d}_duplicated": x["duplicated"],
                       f"{d}_invalid": x["invalid"], f"{d}_in_flight": x["in_flight_at_end"]})
    counts.update(slave_late=srep["core"]["late"], slave_duplicate=srep["core"]["duplicate"],
                  slave_missed=srep["core"]["missed"], master_stale=mrep["core"]["stale"],
                  master_truncated=mrep["core"]["truncated"], master_skipped=mrep["core"]["skipped"],
                  master_too_old=mrep["core"]["too_old"], master_rebooked=mrep["core"]["rebooked"],
                  master_from_future=mrep["core"]["from_future"], slave_from_future=srep["core"]["from_future"])
    if len(M["n"]) == 0 or len(S["n"]) == 0:
        return {"error": "stopped early, before the first tick", "events": events,
                "network_directions": dirs, "network": counts}
    result = SimResult(scenario, M, S, mrep["final_E_cont_J"], srep["final_E_cont_J"], counts,
                       playout_ticks, profile.name)
    summary = metrics.compute(result)
    summary.update(
        tf_s=profile.forward.base_delay_ms(0.0) / 1e3, tb_s=profile.backward.base_delay_ms(0.0) / 1e3,
        realtime=True, wall_s=wall_s,
        stopped_early=any(rep.get("stopped_early") for rep in (mrep, srep, rrep)),
        timing={role: rep.get("timing") for role, rep in (("master", mrep), ("slave", srep))},
        usage={role: rep.get("usage") for role, rep in (("master", mrep), ("slave", srep), ("relay", rrep))},
        relay_delay_error_us=rrep.get("delay_error_us"), network_directions=dirs, events=events)
    return summary


def run(args: argparse.Namespace, scenario: Scenario) -> int:
    import zenoh

    profile = profiles.load(args.profile)              # a bad profile stops the demo here
    session = args.session or f"demo-{os.getpid()}-{secrets.token_hex(3)}"
    keys = common.Keys(session)
    playout = profiles.playout_ticks(profile, scenario.dt_ns)
    check_history(scenario, profiles.max_round_trip_ticks(profile, scenario.dt_ns))
    tmp = None
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        for role in common.ROLES:                  # never report an earlier run's files
            for suffix in (".json", ".npz"):
                (out / f"{role}{suffix}").unlink(missing_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix=f"tdpc-{session}-")
        out = Path(tmp.name)
    stop = threading.Event()
    common.install_stop_handlers(stop)
    endpoints = {role: f"tcp/127.0.0.1:{port}" for role, port in zip(common.ROLES, free_ports(3))}
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps(list(endpoints.values())))
    # the children may come up after the launcher: keep retrying the connections
    conf.insert_json5("connect/timeout_ms", "-1")
    events: list[str] = []
    alive_q: queue.SimpleQueue = queue.SimpleQueue()
    children: dict[str, subprocess.Popen] = {}
    t_start = time.monotonic()
    try:
        with zenoh.open(conf) as z:
            live = z.liveliness().declare_subscriber(
                f"{keys.alive_prefix}/*",
                lambda s: alive_q.put((str(s.key_expr).rsplit("/", 1)[-1], s.kind)), history=True)
            start_pub = common.publisher(z, keys.ctl_start)
            for role in common.ROLES:
                children[role] = subprocess.Popen(child_command(role, args, session, endpoints, out),
                                                  stdout=sys.stderr, stdin=subprocess.DEVNULL)
                print(f"{role} pid {children[role].pid} on {endpoints[role]}", file=sys.stderr, flush=True)
            print(f"demo {session}: relay {endpoints['relay']}, profile {profile.name}, "
                  f"{scenario.controller.name}, ΔT {scenario.timing.dt_s * 1e3:g} ms, "
                  f"{scenario.timing.duration_s:g} s", file=sys.stderr)
            alive: set[str] = set()
            deadline = time.monotonic() + args.start_timeout
            while alive != set(common.ROLES) and not stop.is_set():
                if time.monotonic() > deadline or any(p.poll() is not None for p in children.values()):
                    exited = ", ".join(f"{r} exit {p.poll()}" for r, p in children.items()
                                       if p.poll() is not None)
                    events.append(f"a process did not come up: {exited or 'timeout'}")
                    stop.set()
                    break
                try:
                    role, kind = alive_q.get(timeout=0.05)
                except queue.Empty:
                    continue
                if kind == zenoh.SampleKind.PUT:
                    alive.add(role)
            if not stop.is_set():
                t0 = time.time_ns() + int(START_MARGIN_S * 1e9)
                body = {"cmd": "start", "t0_ns": t0, "dt_ns": scenario.dt_ns,
                        "n_ticks": scenario.n_ticks, "playout_ticks": playout}
                for i in range(3):  # idempotent: a child takes the first it sees
                    start_pub.put(wire.encode("ctl", session, i, time.time_ns(), body))
                events.append(f"started all three, t0 = {t0}")
                print(f"running: t0 = {t0} ns (realtime), {scenario.n_ticks} ticks", file=sys.stderr,
                      flush=True)
            # wait for the children to finish (or for a stop); a watchdog ends a wedged run
            watchdog = time.monotonic() + START_MARGIN_S + scenario.timing.duration_s + WATCHDOG_S
            while not stop.is_set() and any(p.poll() is None for p in children.values()):
                stop.wait(0.05)
                if time.monotonic() > watchdog:
                    events.append(f"watchdog: the run did not end {WATCHDOG_S:g} s after its end")
                    stop.set()
                for role, p in children.items():
                    if p.poll() not in (None, 0):
                        events.append(f"{role} exited with status {p.returncode}")
                        stop.set()
            if stop.is_set():
                events.append("stopping: SIGTERM to the children")
            live.undeclare()
    finally:
        _stop_children(children, events)
    wall = time.monotonic() - t_start
    summary = summarize(scenario, profile, out, playout, wall, events, session)
    if "usage" in summary:
        summary["usage"]["launcher"] = common.cpu_usage()
    if args.json:
        print(common.dumps(summary))
    else:
        print_summary(summary)
    if tmp is not None:
        tmp.cleanup()
    ok = ("error" not in summary and not summary.get("stopped_early")
          and all(p.returncode == 0 for p in children.values())
          and all(x["accounted"] for x in summary["network_directions"].values()))
    return 0 if ok else 1


def _stop_children(children: dict[str, subprocess.Popen], events: list[str]) -> None:
    """SIGTERM whatever still runs, wait up to a second, SIGKILL the rest."""
    for p in children.values():
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE_S
    for role, p in children.items():
        try:
            p.wait(timeout=max(deadline - time.monotonic(), 0.0))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            events.append(f"{role} killed after {STOP_GRACE_S:g} s")


def print_summary(m: dict[str, Any]) -> None:
    if "error" in m:
        print(f"demo failed: {m['error']}")
        for e in m.get("events", []):
            print(f"  {e}")
        return
    print(f"controller      {m['controller']}, profile {m['profile']} (k = {m['round_trip_ticks']} ticks, "
          f"playout D = {m['playout_ticks']})" + ("  [stopped early]" if m["stopped_early"] else ""))
    print(f"stable          {'yes' if m['stable'] else 'NO'}  (peak |v_m| {m['peak_v_m_mps']:.3f}, "
          f"|v_s| {m['peak_v_s_mps']:.3f} m/s)")
    print(f"observer W⁺     min {m['min_W_J']:.5f} J, final {m['final_W_J']:.5f} J")
    print(f"true W          min {m['min_W_true_J']:.5f} J, final {m['final_W_true_J']:.5f} J")
    print(f"continuous E    final {m['final_E_cont_J']:.5f} J")
    print(f"tracking        rms {m['rms_track_mps']:.4f} m/s; prediction rms {m['rms_f_pred_N']:.4f} N")
    print(f"corrections     peak f_PC {m['peak_f_pc_N']:.3f} N, peak v_PC {m['peak_v_pc_mps']:.3f} m/s, "
          f"{m['pc_activations']} ticks")
    for role, t in m["timing"].items():
        if t:
            pe = t["period_error_us"]
            print(f"{role:<15} period error p50 {pe['p50']:.0f} µs, p99 {pe['p99']:.0f} µs, "
                  f"max {pe['max']:.0f} µs; missed deadlines {t['missed_deadlines']} of {t['ticks']}")
    for d, x in m["network_directions"].items():
        extra = (f", late at slave {x['late_at_slave']}" if d == "fwd" else
                 f", stale at master {x['stale_at_master']}")
        print(f"network {d}     sent {x['sent']}, delivered {x['delivered']}, dropped {x['dropped_by_profile']}, "
              f"duplicated {x['duplicated']}, invalid {x['invalid']}, in flight {x['in_flight_at_end']}"
              f"{extra}; {'all accounted for' if x['accounted'] else 'NOT ACCOUNTED'}")
    de = m.get("relay_delay_error_us") or {}
    if de:
        print("relay accuracy  " + ", ".join(f"{d} |applied − profile| p99 {v['p99']:.0f} µs"
                                             for d, v in de.items()))
    print(f"wall            {m['wall_s']:.1f} s")
