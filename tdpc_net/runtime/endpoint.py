"""The master and slave processes: a core on the wall clock, over Zenoh.

Both run the same loop around their core (``tdpc_net.master`` /
``tdpc_net.slave``; no control logic here):

1. open a Zenoh session, declare the subscriber of the incoming direction,
   the publisher of the outgoing one and the liveliness token
   ``tdpc/<session>/alive/<role>``;
2. wait for the launcher's ``start`` (grid start t0 on the realtime clock,
   ΔT, tick count, the slave's playout delay);
3. pace on absolute deadlines; per tick decode and validate everything that
   arrived (an invalid frame is dropped and counted), step the core, publish;
4. write every tick's record, in blocks of 0.1 s, to the spool
   ``<out>/<role>.spool`` (:mod:`tdpc_net.io.spool`; layout
   :mod:`tdpc_net.io.entities`), in the idle time after a tick's work, never
   close to the next deadline — the launcher tails the spool into the run's
   Rerun recording while the run goes on;
5. at the end, or on SIGINT/SIGTERM, add the process's report (timing,
   message counts, final energy) as ``/<role>/report``, close the spool, turn
   it into ``<out>/<role>.rrd`` unless ``--no-rrd``, and write the same report
   to ``<out>/<role>.json``.
"""

from __future__ import annotations

import argparse
import functools
import os
import secrets
import threading
import time
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence

from tdpc_net.controllers import registry
from tdpc_net import wire

from tdpc_net.io import rerun_writer
from tdpc_net.device import ExternalDevice
from tdpc_net.robot import ExternalRobot
from tdpc_net.excitation import HeldLiveCommand, Live
from tdpc_net.master_plant import HeldCommandMasterPlant
from tdpc_net.gc_pause import paused_gc
from tdpc_net.master import MasterCore
from tdpc_net.scenario import Scenario, to_dict
from tdpc_net.slave import SlaveCore
from tdpc_net.io.spool import SpoolWriter

from .device_link import DeviceLink
from .robot_link import RobotLink
from .intent_link import IntentLink
from . import exit_status, liveliness, pacing, runfiles, scheduling, signals, start_message, transport


class RxCounter:
    """Per-direction receive accounting: valid, invalid (by reason), seq gaps, duplicates.

    The sender's identity (``src``, random per process start) is pinned by its
    first valid frame.  Another identity on the key is taken as the sender's
    restart only after the sender was seen gone (``losses()`` has grown since
    the identity was pinned); then its sequence starts afresh and
    ``restarts`` counts it.  Otherwise it is rejected ("second source"), as
    is a frame of an identity already replaced ("old source").  After
    :meth:`mark_lost`, the first frame of the pinned identity stamped later than
    the loss sets ``resumed``: the same process is back (a frozen one), not a
    frame that was still in flight when it died.
    """

    def __init__(self, not_before_ns: int = 0, losses: Callable[[], int] = lambda: 0) -> None:
        self.received = self.invalid = self.duplicates = self.out_of_order = 0
        self.restarts = 0
        self.reasons: dict[str, int] = {}
        self._seen: set[int] = set()
        self.max_seq = -1
        #: frames stamped before this (a process of an earlier run on the same session) are invalid
        self.not_before_ns = not_before_ns
        self.src: int | None = None
        self._old_srcs: set[int] = set()
        self._losses = losses
        self._losses_at_pin = 0
        #: set when the pinned sender is heard from after ``mark_lost``; the loop resets it
        self.resumed = False
        self._lost_at_ns: int | None = None

    def mark_lost(self, wall_ns: int) -> None:
        """The sender was seen gone at ``wall_ns`` (its liveliness token vanished)."""
        self._lost_at_ns = wall_ns

    def _reject(self, reason: str) -> None:
        self.invalid += 1
        self.reasons[reason] = self.reasons.get(reason, 0) + 1

    def accept(self, frame: bytes, session: str, kind: str) -> wire.Envelope | None:
        try:
            env = wire.decode(frame, session=session, kind=kind)
        except wire.InvalidMessage as exc:
            self._reject(exc.reason)
            return None
        if env.stamp_ns < self.not_before_ns:
            self._reject("stamped before this run")
            return None
        if env.src != self.src:
            if env.src in self._old_srcs:
                self._reject("old source")
                return None
            if self.src is not None:
                if self._losses() <= self._losses_at_pin:
                    self._reject("second source")
                    return None
                self._old_srcs.add(self.src)
                self._seen.clear()
                self.max_seq = -1
                self.restarts += 1
                self._lost_at_ns = None
            self.src, self._losses_at_pin = env.src, self._losses()
        elif self._lost_at_ns is not None and env.stamp_ns > self._lost_at_ns:
            self.resumed = True
            self._lost_at_ns = None
        if env.seq in self._seen:
            self.duplicates += 1
            return None
        self._seen.add(env.seq)
        if len(self._seen) > 8192:            # bounded memory: forget far-old sequence numbers
            floor = env.seq - 4096
            self._seen = {s for s in self._seen if s > floor}
        self.received += 1
        if env.seq < self.max_seq:
            self.out_of_order += 1
        self.max_seq = max(self.max_seq, env.seq)
        return env

    def summary(self) -> dict[str, Any]:
        return {"received": self.received, "invalid": self.invalid, "duplicates": self.duplicates,
                "out_of_order": self.out_of_order, "invalid_reasons": self.reasons,
                "sender_restarts": self.restarts}


class _Link:
    """The process's side of the network: decode what arrived, encode and publish."""

    def __init__(self, pub: Any, rx: RxCounter, inbox: transport.ChannelInbox, session: str,
                 kind_in: str, kind_out: str, offset_ns: int, src: int):
        self.pub, self.rx, self.inbox, self.session = pub, rx, inbox, session
        self.kind_in, self.kind_out, self.offset_ns = kind_in, kind_out, offset_ns
        self.src = src
        self.sent = 0

    def received(self) -> tuple[list, int | None]:
        """The bodies that arrived, and the index from which they are a restarted sender's (or None)."""
        accept, session, kind, rx = self.rx.accept, self.session, self.kind_in, self.rx
        out: list = []
        restart_at = None
        for f in self.inbox.drain():
            was = rx.restarts
            env = accept(f, session, kind)
            if env is not None:
                if rx.restarts != was:
                    restart_at = len(out)
                out.append(env.body)
        return out, restart_at

    def stamp_now_ns(self) -> int:
        """Now, on the clock this process stamps its frames with (the realtime clock's estimate)."""
        return time.monotonic_ns() + self.offset_ns

    def send(self, body: Any) -> None:
        stamp = self.stamp_now_ns()
        self.pub.put(wire.encode(self.kind_out, self.session, self.sent, stamp, body, self.src))
        self.sent += 1


class FaultWatch:
    """The loop's view of its peers: safe while one is gone; every change noted (docs/design.md §2.2).

    The safe state is left only once every peer has been back for ``RESUME_S``: a
    resumed or reconnecting peer's liveliness may flap for a few hundred ms (seen: back,
    lost 30 ms later, back again 0.36 s after that), and the loop should not follow it.
    """

    #: how long all peers must have been alive before the safe state is left
    RESUME_S = 0.2

    def __init__(self, watch: liveliness.PeerWatch, report: dict[str, Any], dt_ns: int, *,
                 wall_ns: Callable[[], int] = time.time_ns):
        self.watch, self.dt_ns, self.wall_ns = watch, dt_ns, wall_ns
        self.events: list[dict[str, Any]] = report.setdefault("peer_events", [])
        self.resume_ticks = max(1, round(self.RESUME_S * 1e9 / dt_ns))
        self._up_since: int | None = None      # the tick since which all peers are alive; None: from the start
        #: the roles seen gone at the last ``check``
        self.lost: list[str] = []

    def check(self, n: int) -> bool:
        """Whether tick ``n`` runs in the safe state."""
        self.lost = []
        for role, up in self.watch.poll():
            self.events.append({"tick": n, "peer": role, "alive": up, "wall_ns": self.wall_ns()})
            if not up:
                self.lost.append(role)
            if self.watch.all_up:
                self._up_since = n
        if not self.watch.all_up:
            return True
        return self._up_since is not None and n - self._up_since < self.resume_ticks

    def long_gap(self, skipped: list[int]) -> bool:
        """Missed ticks longer than a lease: the process was frozen, and its device is not held
        at its last command over them (they are booked as safe ticks)."""
        return len(skipped) * self.dt_ns > transport.LEASE_MS * 1_000_000


def _master_loop(core: MasterCore, pacer: pacing.Pacer, link: _Link, record: Callable, idle: Callable,
                 faults: FaultWatch, links: Sequence[SideLink] = ()) -> None:
    safe = False
    while (tick := pacer.next()) is not None:
        n, skipped = tick
        as_safe = faults.long_gap(skipped) or safe   # missed while in the safe state: still safe
        for i in skipped:                 # missed deadlines: no packet, nothing charged
            record(core.safe(i) if as_safe else core.skip(i))
        safe = faults.check(n)
        # the device's and the operator's: a silent device is the safe state too (docs/devices.md)
        safe = any([side.before(n) for side in links]) or safe
        if "slave" in faults.lost:        # it may come back as a new process: budget it as one
            # on the clock of the stamps, a tick on: a dead process's frames are older
            link.rx.mark_lost(link.stamp_now_ns() + faults.dt_ns)
            core.slave_lost()
        received, restart_at = link.received()   # from restart_at on: a new slave process's
        if link.rx.resumed:               # the same process back (it was frozen)
            link.rx.resumed = False
            core.slave_back()
        if safe:
            rec = core.safe(n, received, restart_at=restart_at)
        else:
            pkt, rec = core.step(n, received, restart_at=restart_at)
            link.send(pkt)
        for side in links:
            side.after(n, rec)
        record(rec)
        idle()
    for i in pacer.trailing_skipped:
        record(core.skip(i))


def _slave_loop(core: SlaveCore, pacer: pacing.Pacer, link: _Link, record: Callable, idle: Callable,
                faults: FaultWatch, links: Sequence[SideLink] = ()) -> None:
    safe = False
    while (tick := pacer.next()) is not None:
        m, skipped = tick
        as_safe = faults.long_gap(skipped) or safe   # missed while in the safe state: still safe
        for i in skipped:                 # missed deadlines: hold, no backward packet
            record(core.actuate(i, [], safe=as_safe))
        safe = faults.check(m)
        safe = any([side.before(m) for side in links]) or safe     # a silent robot: the safe state too
        back = core.measure(m)
        if back is not None and not safe:
            link.send(back)
        rec = core.actuate(m, link.received()[0], safe=safe)
        for side in links:
            side.after(m, rec)
        record(rec)
        idle()
    for i in pacer.trailing_skipped:
        record(core.actuate(i, []))


def _final_report(core: MasterCore | SlaveCore, link: _Link, pacer: pacing.Pacer, timing: runfiles.TimingLog,
                  rec: SpoolWriter, start: dict[str, Any], links: Sequence[SideLink]) -> dict[str, Any]:
    """What a process reports of its run at the end (beside its identity and peer events)."""
    return dict(**{side.name: side.summary() for side in links},
                core=_core_counts(core), sent=link.sent, src=link.src, rx=link.rx.summary(),
                usage=runfiles.cpu_usage(), timing={**pacer.summary(), "record_us": timing.record_summary_us()},
                t0_ns=int(start["t0_ns"]), dt_ns=int(start["dt_ns"]), n_ticks=int(start["n_ticks"]),
                playout_ticks=int(start["playout_ticks"]),
                final_E_cont_J=_port_energy(core), recorded_blocks=rec.n_blocks + len(rec.pending))


def _port_energy(core: MasterCore | SlaveCore) -> float:
    return core.plant.E_m_cont_J if isinstance(core, MasterCore) else core.plant.E_s_cont_J


def _core_counts(core: MasterCore | SlaveCore) -> dict[str, int]:
    if isinstance(core, MasterCore):
        return {"stale": core.n_stale, "truncated": core.n_truncated, "skipped": core.n_skipped,
                "too_old": core.n_too_old, "rebooked": core.n_rebooked, "from_future": core.n_from_future,
                "safe": core.n_safe, "slave_restarts": core.n_slave_restarts}
    return {"late": core.n_late, "duplicate": core.n_duplicate, "missed": core.n_missed,
            "from_future": core.n_from_future, "playout_ticks": core.playout_ticks, "safe": core.n_safe,
            "guarded": core.n_guarded}


def run(role: str, scenario: Scenario, args: argparse.Namespace) -> int:
    import zenoh

    keys = transport.Keys(args.session)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    signals.install_stop_handlers(stop)
    rx_key, tx_key, kind_in, kind_out = (
        (keys.bwd_rx, keys.fwd_tx, "bwd", "fwd") if role == "master" else
        (keys.fwd_rx, keys.bwd_tx, "fwd", "bwd"))
    ctl = transport.Inbox()
    report: dict[str, Any] = {"role": role, "session": args.session, "pid": os.getpid(),
                              "incarnation": getattr(args, "incarnation", 0)}
    stem = runfiles.file_stem(role, args)
    rec = runfiles.open_spool(out, stem)
    try:
        with zenoh.open(transport.zenoh_config(args)) as session:
            return _run(role, scenario, args, session, keys, (rx_key, tx_key, kind_in, kind_out),
                        ctl, stop, rec, report)
    finally:
        runfiles.write_json(out / f"{stem}.json", report)
        rec.document(f"/{role}/report", runfiles.dumps(report))
        # the scenario it ran (its length is the start's): a run's files summarise without a launcher
        if "n_ticks" in report:
            ran = scenario.with_overrides({"timing.duration_s": report["n_ticks"] * report["dt_ns"] / 1e9})
            rec.document("/run/scenario", runfiles.dumps(to_dict(ran)))
        runfiles.close_spool(rec, args, role, out)


def _slave_core(scenario: Scenario, playout_ticks: int) -> SlaveCore:
    """The slave's core; its plant a robot process's when ``slave.robot = "external"`` (docs/devices.md)."""
    plant = (ExternalRobot(scenario.environment.K, scenario.timing.dt_s, scenario.slave.robot_timeout_s,
                           playout_ticks) if scenario.slave.robot == "external" else None)
    return SlaveCore(scenario, playout_ticks, control=registry.slave(scenario), plant=plant)


def _master_core(scenario: Scenario) -> MasterCore:
    """The master's core; its plant a device process's when ``master.device = "external"``, its hand's
    command held from the live operator's samples when ``operator.excitation = "live"`` (docs/devices.md)."""
    dt, ex = scenario.timing.dt_s, scenario.excitation
    plant: ExternalDevice | HeldCommandMasterPlant | None = None
    if scenario.master.device == "external":
        plant = ExternalDevice(ex, dt, scenario.master.device_timeout_s)
    elif isinstance(ex, Live):
        plant = HeldCommandMasterPlant(scenario.operator, scenario.master, dt, HeldLiveCommand(ex))
    return MasterCore(scenario, control=registry.master(scenario), plant=plant)


class _Queued(Protocol):
    def queue(self, final: bool = False) -> None: ...


class SideLink(Protocol):
    """What the master's loop asks of a link beside the network's: the device's, the live operator's."""

    name: str

    def before(self, n: int) -> bool: ...       # take what arrived for tick n; whether it runs safe
    def after(self, n: int, rec: Any) -> None: ...
    def queue(self, final: bool = False) -> None: ...   # into the recording, in the loop's idle time
    def summary(self) -> dict[str, Any]: ...
    def undeclare(self) -> None: ...


def _side_links(core: MasterCore | SlaveCore, session: Any, keys: transport.Keys, report: dict[str, Any],
                link: _Link, rec: SpoolWriter, start: dict[str, Any]) -> list[SideLink]:
    """The master's links beside the network's: to a device process, to a live operator (docs/devices.md)."""
    if isinstance(core, SlaveCore):
        if not isinstance(core.plant, ExternalRobot):
            return []
        not_before = link.rx.not_before_ns
        return [RobotLink(session, keys.session, keys.robot_state, keys.robot_command, core.plant, report,
                          stamp_ns=link.stamp_now_ns, src=link.src, recorder=rec, t0_ns=int(start["t0_ns"]),
                          rx_counter=lambda losses: RxCounter(not_before_ns=not_before, losses=losses))]
    out: list[SideLink] = []
    if isinstance(core.plant, ExternalDevice):
        not_before = link.rx.not_before_ns
        out.append(DeviceLink(session, keys.session, keys.device_state, keys.device_force, core.plant, report,
                              stamp_ns=link.stamp_now_ns, src=link.src,
                              rx_counter=lambda losses: RxCounter(not_before_ns=not_before, losses=losses)))
    command = getattr(core.plant, "excitation", None)
    if isinstance(command, HeldLiveCommand):
        out.append(IntentLink(session, keys, core, command, rec, t0_ns=int(start["t0_ns"]),
                              dt_ns=int(start["dt_ns"]), stamp_ns=link.stamp_now_ns, src=link.src))
    return out


def _join(role: str, scenario: Scenario, args: argparse.Namespace, session: Any, keys: transport.Keys,
          ctl: transport.Inbox, stop: threading.Event, watch: liveliness.PeerWatch,
          report: dict[str, Any]) -> tuple[int | None, dict[str, Any] | None, int, int]:
    """Wait for the start message and the peers: (exit status or None to run, start, first tick, offset)."""
    start = start_message.wait_for_start(ctl, args.session, stop, args.start_timeout, wire.decode,
                                         session, keys.ctl_start)
    if start is None:
        report["error"] = "no start message" if not stop.is_set() else "stopped before start"
        return (exit_status.OK if stop.is_set() else exit_status.NO_PEERS), None, 0, 0
    dt_ns = int(start["dt_ns"])
    if dt_ns != scenario.dt_ns:
        report["error"] = f"start says ΔT = {dt_ns} ns, this process was given {scenario.dt_ns} ns"
        return exit_status.BAD_INPUT, start, 0, 0
    t0_real = int(start["t0_ns"])
    offset = pacing.realtime_offset_ns()
    first = pacing.join_tick(t0_real, dt_ns, time.time_ns())
    if first > 0 and role == "master":
        # the controller's state (observer, estimator, history) died with the master that ran
        report["error"] = (f"the run started {(time.time_ns() - t0_real) / 1e9:.1f} s ago: a master cannot "
                           "join a running run (docs/faults.md); start a new run")
        return exit_status.REFUSED, start, first, offset
    report["first_tick"] = first
    if not watch.wait_all(stop, 5.0):
        report["error"] = f"peers not alive at the start: {sorted(set(watch.roles) - watch.alive)}"
        return exit_status.NO_PEERS, start, first, offset
    # Zenoh's threads exist: they run between ticks, and this thread alone under --rt
    background = scheduling.background_threads()
    report["scheduling"] = (scheduling.realtime_pacing(role) if scenario.timing.realtime_scheduling
                            else {"policy": "other"}) | {"background_threads_batch": background}
    return None, start, first, offset


def _drain(args: argparse.Namespace, rec: SpoolWriter, inbox: transport.ChannelInbox, rx: "RxCounter",
           kind_in: str) -> None:
    """What the relay published before the end may still be in transit: count it for a moment
    (received, unused), so that every delivered message is accounted for."""
    grace_end = time.monotonic() + args.drain_s
    while (left := grace_end - time.monotonic()) > 0:
        rec.pump()
        frame = inbox.get(left if not rec.pending else 0.0)
        if frame is not None:
            rx.accept(frame, args.session, kind_in)


def _recording(rec: SpoolWriter, role: str, pacer: pacing.Pacer, link: _Link, links: Sequence[SideLink],
               dt_ns: int, t0_real: int, incarnation: int
               ) -> tuple[rerun_writer.TickTable, runfiles.TimingLog, tuple[_Queued, ...], Callable[[], None]]:
    """The loop's recording: its ticks' table, its timing, what else it queues, and its idle time's work."""
    block = pacing.block_ticks(dt_ns)
    table = rerun_writer.TickTable(rec, role, dt_ns, block, t0_ns=t0_real)
    timing = runfiles.TimingLog(rec, role, pacer, t0_real, block)
    counts = runfiles.CountsLog(rec, role, link, pacer, t0_real, block, incarnation)
    queues: tuple[_Queued, ...] = (timing, counts, *links)   # what else the idle time records, by blocks

    def idle() -> None:               # after a tick's work: record in the time left
        pacer.done()
        t = time.monotonic_ns()
        if t < pacer.next_deadline_ns() - 2 * runfiles.PUMP_MARGIN_NS:   # queueing a block: ~50–150 µs
            table.poll()
            for q in queues:
                q.queue()
        runfiles.pump_until(rec, pacer.next_deadline_ns())
        timing.recorded(time.monotonic_ns() - t)
    return table, timing, queues, idle


def _run(role: str, scenario: Scenario, args: argparse.Namespace, session: Any, keys: transport.Keys,
         link_keys: tuple[str, str, str, str], ctl: transport.Inbox,
         stop: threading.Event, rec: SpoolWriter, report: dict[str, Any]) -> int:
    rx_key, tx_key, kind_in, kind_out = link_keys
    # built before the token: its first build loads scipy's filter, which would make it late for the grid
    core: Any = _master_core(scenario) if role == "master" else None
    inbox = transport.ChannelInbox(session, rx_key)
    ctl_sub = session.declare_subscriber(keys.ctl_start, ctl.callback)
    pub = transport.publisher(session, tx_key)
    token = session.liveliness().declare_token(keys.alive(role))
    launcher = (liveliness.LauncherWatch(session, keys, stop, report, me=role)
                if getattr(args, "supervised", False) else None)
    peer = "slave" if role == "master" else "master"
    watch = liveliness.PeerWatch(session, keys, ("relay", peer))
    status, start, first, offset = _join(role, scenario, args, session, keys, ctl, stop, watch, report)
    if status is not None or start is None:      # no start without an exit status
        if start is None:
            token.undeclare()
        return exit_status.FAILED if status is None else status
    dt_ns, t0_real = int(start["dt_ns"]), int(start["t0_ns"])
    rx = RxCounter(not_before_ns=t0_real - transport.STAMP_SLACK_NS, losses=lambda: watch.losses[peer])
    pacer = pacing.Pacer(t0_real - offset, dt_ns, int(start["n_ticks"]), stop=stop, first_tick=first)
    link = _Link(pub, rx, inbox, args.session, kind_in, kind_out, offset, secrets.randbits(32))
    core = core or _slave_core(scenario, int(start["playout_ticks"]))
    links = _side_links(core, session, keys, report, link, rec, start)
    loop = functools.partial(_master_loop if role == "master" else _slave_loop, links=links)
    faults = FaultWatch(watch, report, dt_ns)
    table, timing, queues, idle = _recording(rec, role, pacer, link, links, dt_ns, t0_real, args.incarnation)
    try:
        with paused_gc(collect_first=True):
            loop(core, pacer, link, table.append, idle, faults)
    except Exception as exc:        # still record what the run produced, then fail
        report["error"] = f"{type(exc).__name__}: {exc}"
        raise
    finally:
        table.flush()
        timing.queue(final=True)
        _drain(args, rec, inbox, rx, kind_in)
        for q in queues[1:]:
            q.queue(final=True)
        report.update(_final_report(core, link, pacer, timing, rec, start, links), stopped_early=stop.is_set())
    for declared in (token, inbox, ctl_sub, *links):
        declared.undeclare()
    watch.close()
    if launcher is not None:
        launcher.close()
    return exit_status.OK
