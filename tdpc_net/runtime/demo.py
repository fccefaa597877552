"""``tdpc-net demo``: master, slave and relay as three child processes, one run (four with a device).

Topology: every process is a Zenoh peer listening on its own free port of
127.0.0.1.  Master and slave connect to the relay — the only process they
exchange data with — and the launcher connects to all three for liveliness
and control.  A peer does not forward between two peers connected only
through it, and none needs to here: every pair that talks has its own link,
and no router sits in the data path (at 1 kHz a router hop cost ~12 % of a
core).  Multicast scouting is off everywhere.

Sequence: validate scenario and profile (a bad one stops here) → open the
launcher's session → spawn the children (and import Rerun's SDK meanwhile) →
wait for their liveliness tokens → publish
``start`` with a grid start ``t0`` a moment ahead → wait for the children to
finish → one summary, with the metric names of ``tdpc-net simulate --json``
(:func:`tdpc_net.analysis.report.realtime_summary`), computed while the run is
recorded (:class:`tdpc_net.analysis.run_summary.RunSummary`).  Recording: the children write spools
(:mod:`tdpc_net.io.spool`); the launcher tails them while the run goes on into
the run's one Rerun stream (``--save`` file, and the live viewer if any), and
adds the blueprint, the scenario, the run info, the summary and the streams
that need both sides.  SIGINT/SIGTERM at any moment: the children are sent
SIGTERM, given a second, then killed; the partial run is still recorded and
reported.

Transport: TCP on 127.0.0.1; with ``--protocol tls --zenoh-config FILE``
TLS on ``localhost`` — the file carries the certificates (README, "TLS"), and
every process of the run and the launcher use it; with ``--certs DIR`` (written
by ``tdpc-net certs``) mutual TLS, each process with its own role's certificate
and the run's access policy (docs/faults.md, "Who may connect").

Live viewing: ``--viewer`` starts the native Rerun viewer, ``--web`` a web
viewer (both bound to 127.0.0.1) that the launcher's stream also goes to.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import os
import secrets
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from tdpc_net import profiles
from tdpc_net.scenario import Scenario, check_history, to_dict

from . import exit_status, runfiles, signals, start_message, transport
from .child import process_command, role_zenoh_config
from .collector import Collector
from .liveliness import PeerWatch
from .memory import Memory
from .events import EventLog
from .offline import as_markdown, contact_line, passive_line
from .outputs import output_file, output_folder
from .scheduling import yield_to_children
from .supervisor import Supervisor, stop_children
from .viewer import Viewer

log = logging.getLogger("tdpc_net.demo")

START_MARGIN_S = 0.5
WATCHDOG_S = 15.0
#: how often the launcher takes the children's spools into the recording.  Rerun's cost is
#: per send far more than per row, and polling often raised the 1 kHz loops' p99 period
#: error and the relay's delay error; every 5 s they are back to the unrecorded figures
#: (docs/recording.md, "How the streams meet").  A live viewer polls often.
COLLECT_PERIOD_S = 5.0
COLLECT_PERIOD_LIVE_S = 0.25


def emulated_device(scenario: Scenario, args: argparse.Namespace) -> bool:
    """Whether the demo starts ``tdpc-net device`` as a fourth process (docs/devices.md)."""
    return scenario.master.device == "external" and args.device == "emulated"


def default_save_path(session: str) -> Path:
    return Path("recordings") / f"{session}-{time.strftime('%Y%m%d-%H%M%S')}.rrd"


def run(args: argparse.Namespace, scenario: Scenario) -> int:
    """One demo run: validate, then the :class:`Launcher`'s phases; the exit status."""
    profile = profiles.load(args.profile)              # a bad profile stops the demo here
    session = args.session or f"demo-{os.getpid()}-{secrets.token_hex(3)}"
    check_history(scenario, profiles.max_round_trip_ticks(profile, scenario.dt_ns))
    tmp = None
    save = output_file(args.save or default_save_path(session), "--save")
    if args.out:
        out = output_folder(args.out, "--out")
        for role in (*transport.ROLES, "device", "robot", "operator", "launcher"):   # never report an earlier run's files
            for suffix in (".json", ".spool", ".rrd"):
                (out / f"{role}{suffix}").unlink(missing_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix=f"tdpc-{session}-")
        out = Path(tmp.name)
    stop = threading.Event()
    signals.install_stop_handlers(stop)
    launcher = Launcher(args, scenario, profile, session=session, out=out, save=save, stop=stop)
    try:
        return launcher.run()
    finally:
        launcher.close_viewers()
        if tmp is not None:
            tmp.cleanup()


class Launcher:
    """One demo run in phases: :meth:`spawn`, :meth:`await_peers`, :meth:`start`,
    :meth:`supervise`, :meth:`collect`, :meth:`report` (:meth:`run` calls them in order).

    Parameters
    ----------
    args : the demo's command line.
    scenario, profile : validated.
    session, out, save : the session name, the processes' run folder, the recording.
    stop : set by SIGINT/SIGTERM (or by the launcher itself) to end the run.
    """

    def __init__(self, args: argparse.Namespace, scenario: Scenario, profile: profiles.Profile, *,
                 session: str, out: Path, save: Path, stop: threading.Event):
        self.args, self.scenario, self.profile = args, scenario, profile
        self.session, self.out, self.save, self.stop = session, out, save, stop
        self.keys = transport.Keys(session)
        self.playout = profiles.playout_ticks(profile, scenario.dt_ns)
        # TLS names the host it verifies: the certificate is for "localhost"
        self.protocol = "tls" if args.certs is not None else args.protocol
        host = "localhost" if self.protocol == "tls" else "127.0.0.1"
        #: the processes it starts: an emulated device too when the master's device is external
        self.roles = (transport.ROLES + (("device",) if emulated_device(scenario, args) else ())
                      + (("robot",) if scenario.slave.robot == "external" else ())
                      + (("operator",) if args.operator == "web" else ()))
        self.endpoints = {role: f"{self.protocol}/{host}:{port}"
                          for role, port in zip(self.roles, transport.free_ports(len(self.roles)))}
        self.events = EventLog()
        self.children: dict[str, subprocess.Popen] = {}
        self.viewer: Viewer | None = None
        self.viewer_url: str | None = None
        self.web_url: str | None = None
        self.collector: Collector | None = None
        self.memory: Memory | None = None
        self.t0 = 0
        self.documents_spool: Any = None
        self.documents_events = -1

    def run(self) -> int:
        import zenoh
        self.open_viewer()
        conf = self.zenoh_config()
        t_start = time.monotonic()
        try:
            with zenoh.open(conf) as z:
                watch = PeerWatch(z, self.keys, self.roles)
                starter = start_message.StartService(z, self.keys)
                # the children end their run when it is gone (docs/faults.md, "A launcher that dies")
                token = z.liveliness().declare_token(self.keys.alive("launcher"))
                self.run_documents(wall_s=None)
                self.spawn()
                # Rerun's SDK takes ~1 s to import: on a thread, while the children start (~1 s: their
                # imports, the master's core), so that a stop meanwhile is heard at once
                rerun_sdk = threading.Thread(target=importlib.import_module, args=("rerun",),
                                             name="import rerun", daemon=True)
                rerun_sdk.start()
                self.await_peers(watch)
                if not self.stop.is_set():
                    rerun_sdk.join()
                    self.collector = self.new_collector()
                self.start(starter)
                self.supervise(watch)
                if self.stop.is_set():
                    self.events.append("stopping: SIGTERM to the children")
                watch.close()
                starter.close()
                token.undeclare()
        finally:
            stop_children(self.children, self.events)
        return self.report(self.collect(time.monotonic() - t_start))

    # -- the phases --------------------------------------------------------------------
    def open_viewer(self) -> None:
        """The live viewer, if asked for (the web server lives as long as the launcher)."""
        if self.args.connect_viewer:
            self.viewer_url = self.args.connect_viewer
            self.events.append(f"viewer at {self.viewer_url}")
            return
        if not (self.args.viewer or self.args.web):
            return
        kind = "web" if self.args.web else "native"
        self.viewer = Viewer(kind, self.out / "viewer.log")
        self.events.append(f"{kind} viewer pid {self.viewer.proc.pid}")
        self.viewer_url, self.web_url = self.viewer.url, self.viewer.web_url
        if self.web_url:
            log.info(f"web viewer: {self.web_url} (pid {self.viewer.proc.pid})")

    def info(self, wall_s: float | None) -> dict[str, Any]:
        """``/run/info``: what the run was, its events so far."""
        profile = self.profile
        return {"kind": "realtime", "session": self.session, "profile": profile.name,
                "tf_s": profile.forward.base_delay_ms(0.0) / 1e3, "tb_s": profile.backward.base_delay_ms(0.0) / 1e3,
                "playout_ticks": self.playout, "t0_ns": self.t0 or None, "wall_s": wall_s, "events": self.events}

    def run_documents(self, *, wall_s: float | None) -> dict[str, str]:
        """``/run/scenario`` and ``/run/info``; also written to ``<out>/launcher.spool`` as the run goes
        (at the start, and when an event is added), for ``tdpc-net report --spools`` should the
        launcher be killed."""
        documents = {"/run/scenario": runfiles.dumps(to_dict(self.scenario)),
                     "/run/info": runfiles.dumps(self.info(wall_s))}
        if self.documents_spool is None:
            self.documents_spool = runfiles.open_spool(self.out, "launcher")
        if len(self.events) != self.documents_events:
            self.documents_events = len(self.events)
            for path, text in documents.items():
                self.documents_spool.document(path, text)
        return documents

    def new_collector(self) -> Collector:
        return Collector(self.save, self.session, self.out, self.viewer_url, scenario=self.scenario,
                         playout_ticks=self.playout, profile=self.profile.name)

    def zenoh_config(self) -> Any:
        """The launcher's own peer: connected to all three processes (retried until they are up),
        listening on 127.0.0.1 only (over TLS when the run is)."""
        listen = ["tls/localhost:0"] if self.protocol == "tls" else transport.DEFAULT_LISTEN
        return transport.session_config(file=role_zenoh_config(self.args, "launcher"), mode="peer", listen=listen,
                                        connect=list(self.endpoints.values()), connect_timeout_ms=-1)

    def spawn(self) -> None:
        """Relay, master and slave as child processes (``<role> pid … on …`` on stderr), writing into
        the run folder (``run folder …``: what ``tdpc-net report --spools`` rebuilds the run from, should
        the launcher be killed)."""
        log.info(f"run folder {self.out}")
        for role in self.roles:
            if self.stop.is_set():
                break
            cmd = process_command(role, self.args, self.session, self.endpoints, self.out)
            log.debug(" ".join(cmd))
            self.children[role] = subprocess.Popen(cmd, stdout=sys.stderr, stdin=subprocess.DEVNULL)
            log.info(f"{role} pid {self.children[role].pid} on {self.endpoints[role]}")
        sc = self.scenario
        log.info(f"demo {self.session}: relay {self.endpoints['relay']}, profile {self.profile.name}, "
                 f"{sc.controller.name}, ΔT {sc.timing.dt_s * 1e3:g} ms, {sc.timing.duration_s:g} s")

    def await_peers(self, watch: PeerWatch) -> None:
        """Until the three liveliness tokens are up; a child that exits or a timeout stops the run."""
        deadline = time.monotonic() + self.args.start_timeout
        while not self.stop.is_set():
            watch.poll()
            if watch.all_up:
                return
            if time.monotonic() > deadline or any(p.poll() is not None for p in self.children.values()):
                exited = ", ".join(f"{r} exit {p.poll()}" for r, p in self.children.items()
                                   if p.poll() is not None)
                self.events.append(f"a process did not come up: {exited or 'timeout'}")
                self.stop.set()
                return
            self.stop.wait(0.05)

    def start(self, starter: start_message.StartService) -> None:
        """Publish the grid start ``t0`` a moment ahead, ΔT, the tick count and the playout delay."""
        collector = self.collector
        if self.stop.is_set() or collector is None:     # no collector: stopped while starting up
            return
        sc = self.scenario
        self.t0 = starter.start(dt_ns=sc.dt_ns, n_ticks=sc.n_ticks, playout_ticks=self.playout,
                                margin_s=START_MARGIN_S)
        collector.started(self.t0)
        self.events.append(f"started all three, t0 = {self.t0}")
        self.run_documents(wall_s=None)                  # with t0, should the launcher be killed
        log.info(f"running: t0 = {self.t0} ns (realtime), {sc.n_ticks} ticks")

    def supervise(self, watch: PeerWatch) -> None:
        """Until the children finish or a stop: record, sample memory, handle faults; a watchdog."""
        sc, args, collector = self.scenario, self.args, self.collector
        self.memory = Memory()
        if collector is None:                 # stopped before the children came up: nothing to watch
            return
        watchdog = time.monotonic() + START_MARGIN_S + sc.timing.duration_s + WATCHDOG_S
        supervisor = Supervisor(args, self.session, self.endpoints, self.out, self.children, collector,
                                self.events, self.stop, self.t0,
                                self.t0 + sc.n_ticks * sc.dt_ns if self.t0 else 0)
        next_poll = 0.0
        idle = not self.stop.is_set() and yield_to_children(True, live=self.viewer_url is not None)
        try:
            while not self.stop.is_set() and any(p.poll() is None for p in self.children.values()):
                self.stop.wait(0.05)
                if time.monotonic() >= next_poll:
                    collector.poll()
                    collector.note_lag(time.time_ns() - self.t0)
                    self.run_documents(wall_s=None)      # the events so far, should the launcher be killed
                    next_poll = time.monotonic() + (COLLECT_PERIOD_LIVE_S if self.viewer_url else COLLECT_PERIOD_S)
                    if self.viewer is not None and (gone := self.viewer.exited()):
                        self.events.append(gone)            # the run goes on, recorded to its file
                        log.warning(gone)
                    if args.status:
                        runfiles.write_json(Path(args.status), {
                            "t_s": collector.live.t_s, "duration_s": sc.timing.duration_s,
                            "min_W_true_J": collector.live.min_W_true_J, "events": self.events})
                self.memory.sample((time.time_ns() - self.t0) / 1e9,
                                   {**{r: p.pid for r, p in self.children.items()}, "launcher": os.getpid()})
                if time.monotonic() > watchdog:
                    self.events.append(f"watchdog: the run did not end {WATCHDOG_S:g} s after its end")
                    self.stop.set()
                supervisor.liveliness(watch)
                supervisor.exits()
                if supervisor.due():
                    self.stop.set()
        finally:
            if idle:
                yield_to_children(False)

    def collect(self, wall_s: float) -> dict[str, Any]:
        """Everything the children wrote into the recording; the run's summary, computed from it."""
        if self.collector is None:                       # stopped before the children were spawned
            self.collector = self.new_collector()
        collector, sc = self.collector, self.scenario
        collector.poll(final=True)                       # what the children wrote until they ended
        if self.t0:
            collector.note_lag(time.time_ns() - self.t0)
        self.events.extend(collector.errors)
        documents = self.run_documents(wall_s=wall_s)
        self.documents_spool.close()                     # the run ended: the recording has them now
        summary = collector.summarize(documents)
        for role in ("device", "robot"):       # the emulated device's and robot's own reports
            if role in summary and (self.out / f"{role}.json").exists():
                summary[role]["process"] = json.loads((self.out / f"{role}.json").read_text(encoding="utf-8"))
        if "usage" in summary:
            summary["usage"]["launcher"] = runfiles.cpu_usage()
        if self.memory is not None and "error" not in summary:
            summary["memory"] = self.memory.summary(sc.timing.duration_s)
        closed = collector.finish(documents, summary, events=self.events.timed(),
                                  scenario_name=self.args.scenario or "paper",
                                  summary_md=as_markdown(print_summary, summary))
        for failed in collector.close_errors:           # a sink that went or stalled: the run is whole
            log.warning(failed)
        return closed

    def report(self, summary: dict[str, Any]) -> int:
        """Print the summary (one JSON object with ``--json``); the exit status."""
        log.info(f"recording: {self.save}")
        if self.args.json:
            print(runfiles.dumps(summary))
        else:
            print_summary(summary)
        sys.stdout.flush()                       # the summary is out while the web viewer still serves
        if self.web_url and not self.stop.is_set():
            log.info(f"web viewer: {self.web_url} — serving until Ctrl-C")
            self.stop.wait()
        ok = ("error" not in summary and not summary.get("stopped_early")
              and all(p.returncode == 0 for p in self.children.values())
              and not any(e.startswith(("fault:", "the run ends")) for e in self.events)
              and all(x["accounted"] for x in summary["network_directions"].values()))
        return exit_status.OK if ok else exit_status.FAILED

    def close_viewers(self) -> None:
        """Stop the web viewer's server (the native viewer outlives the run)."""
        if self.viewer is None or self.viewer.kind != "web":
            return
        v = self.viewer.proc
        v.terminate()
        try:
            v.wait(timeout=5)
        except subprocess.TimeoutExpired:
            v.kill()
            v.wait()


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
    print(f"continuous E    min {m['min_E_cont_J']:.5f} J at {m['min_E_cont_t_s']:.2f} s, "
          f"final {m['final_E_cont_J']:.5f} J")
    print(passive_line(m))
    pred = f"; prediction rms {m['rms_f_pred_N']:.4f} N" if m["rms_f_pred_N"] == m["rms_f_pred_N"] else ""
    print(f"tracking        rms {m['rms_track_mps']:.4f} m/s; force f_m − f_s rms "
          f"{m['rms_force_transparency_N']:.4f} N{pred}; chatter {m['chatter_mps']:.4f} m/s")
    print(f"corrections     peak f_PC {m['peak_f_pc_N']:.3f} N, peak v_PC {m['peak_v_pc_mps']:.3f} m/s, "
          f"{m['pc_activations']} ticks")
    print(contact_line(m))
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
        for who, lost in (x.get("died_with") or {}).items():
            print(f"  died with {who}: {lost.get('sent_never_at_relay', 0)} sent that never reached the relay, "
                  f"{lost['delivered_after_its_last_record']} delivered after its last record")
    for line in _side_lines(m):
        print(line)
    de = m.get("relay_delay_error_us") or {}
    if de:
        print("relay accuracy  " + ", ".join(f"{d} |applied − profile| p99 {v['p99']:.0f} µs"
                                             for d, v in de.items()))
    print(f"wall            {m['wall_s']:.1f} s")


def _side_lines(m: dict[str, Any]) -> list[str]:
    """The summary's lines of the device contract and the live operator, where the run had them."""
    lines = []
    if "device" in m:
        dev, events = m["device"]["master"], m["device"]["events"]
        age = dev.get("state_age_us", {}).get("p50")
        lines.append(f"device          {dev['states']} readings, {dev['gaps']} lost, {dev['rx']['invalid']} invalid; "
                     f"age at the master p50 {'—' if age is None else f'{age:.0f} µs'}; silent {dev['lost']}× "
                     f"({dev['safe_ticks']} safe ticks, {len(events)} events)")
    if "operator" in m:
        op = m["operator"]
        lat = op["latency_us"]["p50"]
        lines.append(f"operator        {op['received']} samples, {op['invalid']} invalid; page → master p50 "
                     f"{'—' if lat is None else f'{lat / 1e3:.1f} ms'}")
    return lines
