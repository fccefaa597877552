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
finish → one summary, with the metric names of ``tdpc-net simulate --json``
(:func:`tdpc_net.analysis.report.summarize`).  Recording: the children write spools
(:mod:`tdpc_net.io.spool`); the launcher tails them while the run goes on into
the run's one Rerun stream (``--save`` file, and the live viewer if any), and
adds the blueprint, the scenario, the run info, the summary and the streams
that need both sides.  SIGINT/SIGTERM at any moment: the children are sent
SIGTERM, given a second, then killed; the partial run is still recorded and
reported.

Transport: TCP on 127.0.0.1, or with ``--protocol tls --zenoh-config FILE``
TLS on ``localhost`` — the file carries the certificates (README, "TLS"), and
every process of the run and the launcher use it.

Live viewing: ``--viewer`` starts the native Rerun viewer, ``--web`` a web
viewer (both bound to 127.0.0.1) that the launcher's stream also goes to.
"""

from __future__ import annotations

import argparse
import logging
import importlib
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from tdpc_net import profiles

from tdpc_net.io import recording, spool

from tdpc_net.analysis import report
from tdpc_net.scenario import Scenario, check_history, to_dict

from . import exit_status, liveliness, runfiles, signals, start_message, transport
from .child import command
from .outputs import output_file, output_folder
from .verbosity import argv as verbosity_argv, start_zenoh_log

log = logging.getLogger("tdpc_net.demo")

START_MARGIN_S = 0.5
STOP_GRACE_S = 1.0
WATCHDOG_S = 15.0
#: how often the launcher takes the children's spools into the recording.  Rerun's cost is
#: per send far more than per row: polling every 0.25–0.5 s raised the 1 kHz loops' p99
#: period error by ~150 µs and the relay's p99 delay error by ~200 µs on this 2-core
#: machine; every 5 s it is back to the unrecorded figures.  A live viewer polls often.
COLLECT_PERIOD_S = 5.0
COLLECT_PERIOD_LIVE_S = 0.25
VIEWER_START_S = 10.0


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
                  out: Path, incarnation: int = 0) -> list[str]:
    cmd = [*command(), role, "--session", session,
           "--listen", endpoints[role], "--out", str(out), "--start-timeout", str(args.start_timeout),
           "--recording-id", session, "--no-rrd", "--incarnation", str(incarnation),
           *verbosity_argv(args.log_level)]
    if role != "relay":
        cmd += ["--connect", endpoints["relay"]]
    if args.zenoh_config is not None:
        cmd += ["--zenoh-config", str(args.zenoh_config)]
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


def rerun_binary() -> str:
    """The Rerun viewer binary of rerun-sdk (not the Python wrapper, so that stopping it stops it)."""
    import rerun_cli
    binary = Path(rerun_cli.__file__).parent / "rerun"
    if not binary.exists():
        raise FileNotFoundError(f"{binary}: the Rerun viewer binary of rerun-sdk is missing")
    return str(binary)


def rss_mib(pid: int) -> float | None:
    """Resident set size of a process [MiB] (Linux /proc), None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


class Memory:
    """RSS of every process of the run, sampled every second, and its growth per hour.

    The growth is the least-squares slope over the samples after the first
    quarter of the run (start-up: imports, first allocations), per process: a
    restarted one is ``<role>.K``.  The children keep ~40 bytes per tick for their end-of-run
    timing percentiles and the relay 4 bytes per message; the launcher keeps
    the whole run for the summary (docs/faults.md, "memory").
    """

    PERIOD_S = 1.0

    def __init__(self) -> None:
        self.samples: dict[str, list[tuple[float, float]]] = {}
        self._names: dict[int, str] = {}       # pid → the name its samples go under
        self._next = 0.0

    def sample(self, t_s: float, pids: dict[str, int]) -> None:
        if time.monotonic() < self._next:
            return
        self._next = time.monotonic() + self.PERIOD_S
        for role, pid in pids.items():
            if pid not in self._names:
                k = sum(name.split(".")[0] == role for name in self._names.values())
                self._names[pid] = role if k == 0 else f"{role}.{k}"
            if (rss := rss_mib(pid)) is not None:
                self.samples.setdefault(self._names[pid], []).append((t_s, rss))

    def summary(self, duration_s: float) -> dict[str, dict[str, float | None]]:
        out = {}
        for role, xs in self.samples.items():
            t, rss = np.array(xs).T
            late = t >= duration_s / 4
            slope = (float(np.polyfit(t[late], rss[late], 1)[0] * 3600)
                     if late.sum() >= 5 and np.ptp(t[late]) > 0 else None)
            out[role] = {"rss_first_mib": float(rss[0]), "rss_last_mib": float(rss[-1]),
                         "rss_max_mib": float(rss.max()), "growth_mib_per_h": slope, "samples": int(t.size)}
        return out


class LiveFigures:
    """A recorder that keeps only what a progress line shows: run time and the lowest W_true
    so far, as the master knows it (the confirmed energy of ``/master/energy/observer``)."""

    pending = False

    def __init__(self) -> None:
        self.t_s = 0.0
        self.min_W_true_J = 0.0
        self._col: int | None = None

    def names(self, path: str, names: Any) -> None:
        if path == "/master/energy/observer":
            self._col = list(names).index("W_true_J")

    def document(self, path: str, text: str) -> None:
        pass

    def queue(self, path: str, values: np.ndarray, **lines: Any) -> None:
        if path == "/master/energy/observer" and self._col is not None and len(values):
            self.min_W_true_J = min(self.min_W_true_J, float(values[:, self._col].min()))
            self.t_s = float(lines["time_ns"][-1]) / 1e9

    def pump(self) -> bool:
        return False


class Collector:
    """The run's one Rerun recording, fed from the children's spools while they run.

    The launcher is not paced, so the Rerun SDK's cost lands here and not in
    the 1 kHz loops.  Everything also goes into a :class:`RecordedBuilder`, from
    which the summary is computed — the same data ``tdpc-net report`` reads
    back from the file.
    """

    def __init__(self, save: Path, session: str, out: Path, viewer_url: str | None):
        save.parent.mkdir(parents=True, exist_ok=True)
        self.stream = recording.open_stream(session, save=save, grpc_url=viewer_url)
        self.stream.send_blueprint(recording.blueprint())
        self.rerun = recording.Recorder(self.stream)
        self.built = recording.RecordedBuilder(session)
        self.out = out
        #: per role, the spools of its processes in order (a restarted one writes <role>.K.spool)
        self.readers = {role: [spool.SpoolReader(out / f"{role}.spool")] for role in transport.ROLES}
        self.live = LiveFigures()
        self.tee = recording.Tee(self.rerun, self.built, self.live)

    def add_incarnation(self, role: str, k: int) -> None:
        self.readers[role].append(spool.SpoolReader(self.out / f"{role}.{k}.spool"))

    def poll(self, *, final: bool = False) -> None:
        """Take what the spools completed since the last call, and send it.

        ``final``: the children have ended, so bytes left over in a spool are an error.
        """
        for readers in self.readers.values():
            for reader in readers:
                spool.replay(reader.read_new(), self.tee)
                if final:
                    reader.finish()
        self.rerun.drain()

    @property
    def errors(self) -> list[str]:
        """Spools that could not be read to their end (what came before is recorded)."""
        return [r.error for readers in self.readers.values() for r in readers if r.error]

    def finish(self, recorded: recording.Recorded, documents: dict[str, str],
               summary: dict[str, Any]) -> str | None:
        """Run documents, the summary and the two-sided streams; close the file.

        Returns what went wrong closing a sink (the file is written regardless), or None.
        """
        try:
            for key, text in documents.items():
                self.rerun.document(key, text)
            self.rerun.document("/run/summary", runfiles.dumps(summary))
            if "error" not in summary:
                result = recording.load_result(recorded)
                recording.queue_derived(self.rerun, result)
                recording.queue_round_trip(self.rerun, recorded, result)
        finally:
            failed = runfiles.close_recording(self.stream, self.rerun)
        return failed

    def recorded(self) -> recording.Recorded:
        return self.built.build(source="demo")


def yield_to_children(idle: bool) -> bool:
    """While the run goes on, every thread of the launcher yields to the children's loops.

    SCHED_IDLE runs a thread only when a CPU has nothing else to do, and a
    waking child preempts it at once; switching to it and back needs no
    privilege.  Linux schedules threads, so all of the launcher's (its own, the
    Zenoh runtime's, the Rerun SDK's) are switched.  Not during start-up and
    shut-down, when the children's imports would starve the launcher, and not
    at all where the switch back is not allowed (an unprivileged user whose
    RLIMIT_NICE is below 20).  Returns whether the switch was made.
    """
    if idle and not _may_leave_sched_idle():
        return False
    policy = os.SCHED_IDLE if idle else os.SCHED_OTHER
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(tid), policy, os.sched_param(0))
        except OSError:                 # a thread that has just ended
            pass
    return True


def _may_leave_sched_idle() -> bool:
    """Leaving SCHED_IDLE needs RLIMIT_NICE ≥ 20 (nice 0 allowed) or privilege (Linux)."""
    import resource
    if not hasattr(os, "SCHED_IDLE") or not os.path.isdir("/proc/self/task"):
        return False
    soft = resource.getrlimit(resource.RLIMIT_NICE)[0]
    return os.geteuid() == 0 or soft == resource.RLIM_INFINITY or soft >= 20


def default_save_path(session: str) -> Path:
    return Path("recordings") / f"{session}-{time.strftime('%Y%m%d-%H%M%S')}.rrd"


def start_viewer(kind: str, events: list[str]) -> tuple[subprocess.Popen, str, str | None]:
    """A Rerun viewer on 127.0.0.1: (process, SDK url, web url or None)."""
    grpc_port, web_port = free_ports(2)
    cmd = [rerun_binary(), "--bind", "127.0.0.1", "--port", str(grpc_port)]
    web = None
    if kind == "web":
        cmd += ["--serve-web", "--web-viewer-port", str(web_port)]
        web = f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp://127.0.0.1:{grpc_port}/proxy"
    else:
        cmd += ["--expect-data-soon"]
    # its own session: Ctrl-C in the terminal goes to the launcher, which stops the web server
    # when it ends; the native viewer outlives the run
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    events.append(f"{kind} viewer pid {proc.pid}")
    deadline = time.monotonic() + VIEWER_START_S      # announce it once it is listening
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", web_port if web else grpc_port), timeout=0.2).close()
            break
        except OSError:
            time.sleep(0.05)
    if proc.poll() is not None:
        raise FileNotFoundError(f"the Rerun viewer exited at start (status {proc.returncode}): "
                                "no display here? Record headless and open the .rrd later")
    return proc, f"rerun+http://127.0.0.1:{grpc_port}/proxy", web


def run(args: argparse.Namespace, scenario: Scenario) -> int:
    profile = profiles.load(args.profile)              # a bad profile stops the demo here
    session = args.session or f"demo-{os.getpid()}-{secrets.token_hex(3)}"
    keys = transport.Keys(session)
    playout = profiles.playout_ticks(profile, scenario.dt_ns)
    check_history(scenario, profiles.max_round_trip_ticks(profile, scenario.dt_ns))
    tmp = None
    save = output_file(args.save or default_save_path(session), "--save")
    if args.out:
        out = output_folder(args.out, "--out")
        for role in transport.ROLES:                  # never report an earlier run's files
            for suffix in (".json", ".spool", ".rrd"):
                (out / f"{role}{suffix}").unlink(missing_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix=f"tdpc-{session}-")
        out = Path(tmp.name)
    stop = threading.Event()
    signals.install_stop_handlers(stop)
    events: list[str] = []
    viewers: list[subprocess.Popen] = []
    try:
        return _run(args, scenario, profile, session, keys, playout, out, save, stop, events, viewers)
    finally:
        for v in viewers:               # the web server lives as long as the launcher
            v.terminate()
            try:
                v.wait(timeout=5)
            except subprocess.TimeoutExpired:
                v.kill()
                v.wait()
        if tmp is not None:
            tmp.cleanup()


def _run(args: argparse.Namespace, scenario: Scenario, profile: profiles.Profile, session: str,
         keys: transport.Keys, playout: int, out: Path, save: Path, stop: threading.Event,
         events: list[str], viewers: list[subprocess.Popen]) -> int:
    import zenoh

    viewer, viewer_url, web_url = None, None, None
    if args.viewer or args.web:
        viewer, viewer_url, web_url = start_viewer("web" if args.web else "native", events)
        if args.web:
            viewers.append(viewer)
        if web_url:
            log.info(f"web viewer: {web_url}")
    # TLS names the host it verifies: the certificate is for "localhost"
    host = "localhost" if args.protocol == "tls" else "127.0.0.1"
    endpoints = {role: f"{args.protocol}/{host}:{port}" for role, port in zip(transport.ROLES, free_ports(3))}
    start_zenoh_log()
    conf = zenoh.Config.from_file(str(args.zenoh_config)) if args.zenoh_config else zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps(list(endpoints.values())))
    conf.insert_json5("listen/endpoints", json.dumps(transport.DEFAULT_LISTEN))   # Zenoh's default: all interfaces
    transport.fault_detection(conf)
    # the children may come up after the launcher: keep retrying the connections
    conf.insert_json5("connect/timeout_ms", "-1")
    children: dict[str, subprocess.Popen] = {}
    collector: Collector | None = None
    memory: Memory | None = None
    importlib.import_module("rerun")    # the SDK's import takes a second: not while a stop may come
    t_start = time.monotonic()
    try:
        with zenoh.open(conf) as z:
            watch = liveliness.PeerWatch(z, keys, transport.ROLES)
            starter = start_message.StartService(z, keys)
            for role in transport.ROLES:
                if stop.is_set():
                    break
                cmd = child_command(role, args, session, endpoints, out)
                log.debug(" ".join(cmd))
                children[role] = subprocess.Popen(cmd, stdout=sys.stderr, stdin=subprocess.DEVNULL)
                log.info(f"{role} pid {children[role].pid} on {endpoints[role]}")
            collector = Collector(save, session, out, viewer_url)
            log.info(f"demo {session}: relay {endpoints['relay']}, profile {profile.name}, "
                  f"{scenario.controller.name}, ΔT {scenario.timing.dt_s * 1e3:g} ms, "
                  f"{scenario.timing.duration_s:g} s")
            deadline = time.monotonic() + args.start_timeout
            while not stop.is_set():
                watch.poll()
                if watch.all_up:
                    break
                if time.monotonic() > deadline or any(p.poll() is not None for p in children.values()):
                    exited = ", ".join(f"{r} exit {p.poll()}" for r, p in children.items()
                                       if p.poll() is not None)
                    events.append(f"a process did not come up: {exited or 'timeout'}")
                    stop.set()
                    break
                stop.wait(0.05)
            t0 = 0
            if not stop.is_set():
                t0 = starter.start(dt_ns=scenario.dt_ns, n_ticks=scenario.n_ticks, playout_ticks=playout,
                                   margin_s=START_MARGIN_S)
                events.append(f"started all three, t0 = {t0}")
                log.info(f"running: t0 = {t0} ns (realtime), {scenario.n_ticks} ticks")
            # wait for the children to finish (or for a stop); a watchdog ends a wedged run
            watchdog = time.monotonic() + START_MARGIN_S + scenario.timing.duration_s + WATCHDOG_S
            supervisor = Supervisor(args, session, endpoints, out, children, collector, events, stop,
                                    t0, t0 + scenario.n_ticks * scenario.dt_ns if t0 else 0)
            next_poll = 0.0
            memory = Memory()
            idle = not stop.is_set() and yield_to_children(True)
            try:
                while not stop.is_set() and any(p.poll() is None for p in children.values()):
                    stop.wait(0.05)
                    if time.monotonic() >= next_poll:
                        collector.poll()
                        next_poll = time.monotonic() + (COLLECT_PERIOD_LIVE_S if viewer else COLLECT_PERIOD_S)
                        if args.status:
                            runfiles.write_json(Path(args.status), {
                                "t_s": collector.live.t_s, "duration_s": scenario.timing.duration_s,
                                "min_W_true_J": collector.live.min_W_true_J, "events": events})
                    memory.sample((time.time_ns() - t0) / 1e9,
                                  {**{r: p.pid for r, p in children.items()}, "launcher": os.getpid()})
                    if time.monotonic() > watchdog:
                        events.append(f"watchdog: the run did not end {WATCHDOG_S:g} s after its end")
                        stop.set()
                    supervisor.liveliness(watch)
                    supervisor.exits()
                    if supervisor.due():
                        stop.set()
            finally:
                if idle:
                    yield_to_children(False)
            if stop.is_set():
                events.append("stopping: SIGTERM to the children")
            watch.close()
            starter.close()
    finally:
        _stop_children(children, events)
    wall = time.monotonic() - t_start
    if collector is None:                            # stopped before the children were spawned
        collector = Collector(save, session, out, viewer_url)
    collector.poll(final=True)                       # what the children wrote until they ended
    events.extend(collector.errors)
    recorded = collector.recorded()
    reports = report.reports_of(recorded)
    info = {"kind": "realtime", "session": session, "profile": profile.name,
            "tf_s": profile.forward.base_delay_ms(0.0) / 1e3, "tb_s": profile.backward.base_delay_ms(0.0) / 1e3,
            "playout_ticks": playout, "wall_s": wall, "events": events,
            "final_E_m_cont_J": (reports["master"] or {}).get("final_E_cont_J", float("nan")),
            "final_E_s_cont_J": (reports["slave"] or {}).get("final_E_cont_J", float("nan"))}
    documents = {"/run/scenario": runfiles.dumps(to_dict(scenario)), "/run/info": runfiles.dumps(info)}
    recorded.documents.update(documents)
    try:
        summary = report.summarize(recorded)
    except ValueError as exc:                    # e.g. a process recorded some groups but not others
        summary = {"error": str(exc), "events": events}
    if "usage" in summary:
        summary["usage"]["launcher"] = runfiles.cpu_usage()
    if memory is not None and "error" not in summary:
        summary["memory"] = memory.summary(scenario.timing.duration_s)
    failed = collector.finish(recorded, documents, summary)
    if failed:                                       # e.g. the live viewer was closed mid-run
        summary.setdefault("events", []).append(failed)
    summary["recording"] = str(save)
    log.info(f"recording: {save}")
    if args.json:
        print(runfiles.dumps(summary))
    else:
        print_summary(summary)
    if web_url and not stop.is_set():
        log.info(f"web viewer: {web_url} — serving until Ctrl-C")
        stop.wait()
    ok = ("error" not in summary and not summary.get("stopped_early")
          and all(p.returncode == 0 for p in children.values())
          and not any(e.startswith(("fault:", "the run ends")) for e in events)
          and all(x["accounted"] for x in summary["network_directions"].values()))
    return exit_status.OK if ok else exit_status.FAILED


#: how often one role may be restarted in a run
MAX_RESTARTS = 3
#: a process is not restarted when less than this is left of the run
RESTART_MIN_LEFT_S = 3.0
#: a run that ends because a process is gone lets the others settle in the safe state this long
SETTLE_S = 1.0


class Supervisor:
    """What the launcher does about faults while the run goes on (docs/faults.md).

    * a peer's liveliness token going and coming back is an event (``fault: …
      lost`` / ``… back``), timed from the grid start;
    * a child that exits before the end with a non-zero status is an event; a
      slave or relay is restarted into the running run (``--incarnation K``,
      up to :data:`MAX_RESTARTS` times, not in the last
      :data:`RESTART_MIN_LEFT_S`), unless ``--no-restart``; the master is not —
      the controller's state died with it, so the run ends with that message,
      after :data:`SETTLE_S` in which the others are in the safe state (the
      slave's arm comes to rest on the recording).
    """

    def __init__(self, args: argparse.Namespace, session: str, endpoints: dict[str, str], out: Path,
                 children: dict[str, subprocess.Popen], collector: "Collector", events: list[str],
                 stop: threading.Event, t0_real_ns: int, end_real_ns: int):
        self.args, self.session, self.endpoints, self.out = args, session, endpoints, out
        self.children, self.collector, self.events, self.stop = children, collector, events, stop
        self.t0, self.end = t0_real_ns, end_real_ns
        self.restarts = {role: 0 for role in transport.ROLES}
        self.ending_at: float | None = None

    def _t(self) -> str:
        return f"t = {(time.time_ns() - self.t0) / 1e9:.2f} s"

    def liveliness(self, watch: liveliness.PeerWatch) -> None:
        for role, up in watch.poll():
            if up:
                self.events.append(f"fault: {role} back (liveliness) at {self._t()}")
            elif time.time_ns() < self.end:            # not the normal end of the run
                self.events.append(f"fault: {role} lost (liveliness) at {self._t()}")

    def exits(self) -> None:
        for role, p in list(self.children.items()):
            rc = p.poll()
            if rc in (None, 0) or getattr(p, "handled", False):
                continue
            p.handled = True                           # type: ignore[attr-defined]
            how = f"signal {-rc}" if rc < 0 else f"status {rc}"
            self.events.append(f"fault: {role} exited with {how} at {self._t()}")
            left_s = (self.end - time.time_ns()) / 1e9
            if role == "master":
                why = "the controller's state (observer, estimator) died with it"
            elif self.args.no_restart:
                why = "--no-restart"
            elif self.restarts[role] >= MAX_RESTARTS:
                why = f"already restarted {MAX_RESTARTS} times"
            elif left_s < RESTART_MIN_LEFT_S:
                why = f"only {left_s:.1f} s of the run left"
            else:
                self.restart(role)
                continue
            self.events.append(f"the run ends: {role} is gone and not restarted ({why}); "
                               f"the others stop after {SETTLE_S:g} s in the safe state")
            self.ending_at = time.monotonic() + SETTLE_S

    def due(self) -> bool:
        """A run that ends because a process is gone: the settling time is over."""
        return self.ending_at is not None and time.monotonic() >= self.ending_at

    def restart(self, role: str) -> None:
        self.restarts[role] += 1
        k = self.restarts[role]
        p = subprocess.Popen(child_command(role, self.args, self.session, self.endpoints, self.out, k),
                             stdout=sys.stderr, stdin=subprocess.DEVNULL)
        self.children[role] = p
        self.collector.add_incarnation(role, k)
        self.events.append(f"fault: {role} restarted as pid {p.pid} (incarnation {k}) at {self._t()}")
        log.info(f"{role} pid {p.pid} on {self.endpoints[role]} (restarted)")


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
    pred = f"; prediction rms {m['rms_f_pred_N']:.4f} N" if m["rms_f_pred_N"] == m["rms_f_pred_N"] else ""
    print(f"tracking        rms {m['rms_track_mps']:.4f} m/s; force f_m − f_s rms "
          f"{m['rms_force_transparency_N']:.4f} N{pred}")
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
