"""What the three processes and the launcher share: Zenoh set-up, keys, clocks, pacing.

* Zenoh: peer mode, multicast scouting off, explicit endpoints on 127.0.0.1 by
  default (``--connect``, ``--listen``, ``--mode``, ``--zenoh-config FILE.json5``).
* Keys (docs/design.md §2.2): ``tdpc/<session>/{fwd,bwd}/{tx,rx}``, liveliness tokens
  ``tdpc/<session>/alive/<role>``, control under ``tdpc/<session>/ctl/…``.
* Clocks: the launcher fixes the grid start ``t0`` on the realtime clock (so
  that hosts synchronised by NTP/PTP share it); each process maps it once to
  its monotonic clock and paces on absolute deadlines ``t0 + n·ΔT``.
* Callbacks only hand the payload to a queue; the tick loop does the work.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
import os
import queue
import signal
import sys
import threading
import time
from array import array
from pathlib import Path
from typing import Any, Callable

import numpy as np

from tdpc_net import wire
from tdpc_net.histogram import LogHistogram

ROLES = ("master", "slave", "relay")
log = logging.getLogger("tdpc_net.runtime")


class Keys:
    """Key expressions of one session (docs/design.md §2.2)."""

    def __init__(self, session: str):
        if not session or any(c in session for c in "/*$?#"):
            raise ValueError(f"session name {session!r} must be non-empty and free of / * $ ? #")
        base = f"tdpc/{session}"
        self.session = session
        self.fwd_tx, self.fwd_rx = f"{base}/fwd/tx", f"{base}/fwd/rx"
        self.bwd_tx, self.bwd_rx = f"{base}/bwd/tx", f"{base}/bwd/rx"
        self.alive_prefix = f"{base}/alive"
        self.ctl_start, self.ctl_stop = f"{base}/ctl/start", f"{base}/ctl/stop"
        self.ctl_done = f"{base}/ctl/done"

    def alive(self, role: str) -> str:
        return f"{self.alive_prefix}/{role}"


# -- Zenoh ----------------------------------------------------------------------------------

def add_zenoh_args(p: argparse.ArgumentParser, *, session_required: bool = False) -> None:
    g = p.add_argument_group("Zenoh")
    if session_required:
        g.add_argument("--session", required=True,
                       help="session name scoping every key; every process of one run is given the same")
    else:
        g.add_argument("--session", help="session name scoping every key (default: unique per launch)")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:0 (repeatable)")
    g.add_argument("--mode", choices=["peer", "client", "router"], default="peer",
                   help="Zenoh mode: peers (one host), or a router and its clients (several hosts)")
    g.add_argument("--zenoh-config", metavar="FILE.json5", type=Path,
                   help="a Zenoh configuration file (TLS, access control, …); "
                        "--mode/--connect/--listen given on the command line override it")


DEFAULT_LISTEN = ["tcp/127.0.0.1:0"]


def zenoh_config(args: argparse.Namespace):
    """A zenoh.Config: the file (if any), then mode and endpoints; multicast scouting off.

    Without ``--listen`` (and without a file that says where to listen) a process
    listens on an ephemeral port of 127.0.0.1 only, never on all interfaces.
    """
    import zenoh
    from .verbosity import start_zenoh_log
    start_zenoh_log()
    if args.zenoh_config is not None:
        if not args.zenoh_config.exists():
            raise FileNotFoundError(f"--zenoh-config {args.zenoh_config}: no such file")
        conf = zenoh.Config.from_file(str(args.zenoh_config))
        # Zenoh's own default listens on all interfaces: keep the file's endpoints
        # only when the file names some
        file_listens = re.search(r"\blisten\b", args.zenoh_config.read_text(encoding="utf-8")) is not None
    else:
        conf = zenoh.Config()
        file_listens = False
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("mode", json.dumps(args.mode))
    fault_detection(conf)
    listen = args.listen or (None if file_listens else DEFAULT_LISTEN)
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if args.connect:
        conf.insert_json5("connect/endpoints", json.dumps(args.connect))
    # the hosts of a run come up in any order: wait for the endpoints (a client fails at once
    # otherwise), as long as the process waits for its start
    conf.insert_json5("connect/timeout_ms", str(int(1000 * getattr(args, "start_timeout", 30.0))))
    conf.insert_json5("connect/exit_on_failure", "false")
    return conf


#: Zenoh link lease [ms]: a peer that stops answering (frozen, unplugged) is declared gone —
#: its liveliness token dropped — after at most this long; a killed one at once (its TCP
#: connection closes).  Keep-alives go out 4 times per lease.
LEASE_MS = 1000
#: how soon a lost connection to a configured endpoint is retried (then doubling up to 1 s)
RECONNECT_MS = 100


def fault_detection(conf: Any) -> None:
    """The lease and reconnection settings every process of a run uses (docs/faults.md)."""
    conf.insert_json5("transport/link/tx/lease", str(LEASE_MS))
    conf.insert_json5("transport/link/tx/keep_alive", "4")
    conf.insert_json5("connect/retry", json.dumps({"period_init_ms": RECONNECT_MS, "period_max_ms": 1000,
                                                   "period_increase_factor": 2}))


class PeerWatch:
    """Liveliness of the other processes of the session (docs/design.md §2.2).

    The Zenoh callback only enqueues ``(role, alive)``; the tick loop calls
    :meth:`poll`, which applies the changes and returns them.  ``losses[role]``
    counts how often a peer was seen gone — a new sender identity on a key is
    trusted only after its predecessor was (see ``RxCounter``).
    """

    def __init__(self, session: Any, keys: "Keys", roles: tuple[str, ...]):
        import zenoh
        self._put = zenoh.SampleKind.PUT
        self.roles = roles
        self.alive: set[str] = set()
        self.losses = {r: 0 for r in roles}
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self._sub = session.liveliness().declare_subscriber(f"{keys.alive_prefix}/*", self._callback, history=True)

    def _callback(self, sample: Any) -> None:
        self._q.put((str(sample.key_expr).rsplit("/", 1)[-1], sample.kind == self._put))

    def poll(self) -> list[tuple[str, bool]]:
        """Apply what the callback saw since the last call; the changes of watched roles."""
        changes = []
        q = self._q
        while not q.empty():
            role, up = q.get_nowait()
            if role not in self.roles or (role in self.alive) == up:
                continue
            if up:
                self.alive.add(role)
            else:
                self.alive.discard(role)
                self.losses[role] += 1
            changes.append((role, up))
        return changes

    @property
    def all_up(self) -> bool:
        return len(self.alive) == len(self.roles)

    def wait_all(self, stop: threading.Event, timeout_s: float) -> bool:
        """Until every watched peer is alive (or stop / timeout)."""
        deadline = time.monotonic() + timeout_s
        while not stop.is_set() and time.monotonic() < deadline:
            self.poll()
            if self.all_up:
                return True
            stop.wait(0.01)
        return False

    def close(self) -> None:
        self._sub.undeclare()


class Inbox:
    """Zenoh callback → tick loop hand-off: the callback only enqueues bytes."""

    def __init__(self) -> None:
        self._q: queue.SimpleQueue[bytes] = queue.SimpleQueue()

    def callback(self, sample: Any) -> None:
        self._q.put(sample.payload.to_bytes())

    def put(self, frame: bytes) -> None:
        self._q.put(frame)

    def drain(self) -> list[bytes]:
        out = []
        get = self._q.get_nowait
        try:
            while True:
                out.append(get())
        except queue.Empty:
            return out

    def get(self, timeout: float) -> bytes | None:
        try:
            return self._q.get(timeout=max(timeout, 0.0))
        except queue.Empty:
            return None


def publisher(session: Any, key: str):
    """A publisher that never drops silently: congestion control BLOCK."""
    import zenoh
    return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK,
                                      express=True)


# -- clocks and pacing ----------------------------------------------------------------------

def realtime_offset_ns() -> int:
    """realtime − monotonic, sampled tightly (the smallest of a few bracketed reads)."""
    best, offset = None, 0
    for _ in range(5):
        a = time.monotonic_ns()
        r = time.time_ns()
        b = time.monotonic_ns()
        if best is None or b - a < best:
            best, offset = b - a, r - (a + b) // 2
    return offset


class Pacer:
    """Absolute-deadline pacing on the monotonic clock.

    ``next()`` sleeps until the deadline ``t0 + n·ΔT`` of the next tick and
    returns ``(n, skipped)``: a tick that could only start more than half a
    period after its deadline is skipped — counted as a missed deadline, never
    run late in a burst with the next — and ``skipped`` lists the indices.  Period error (lateness of the wake-up
    against the deadline) and step time are recorded for every tick.
    """

    def __init__(self, t0_mono_ns: int, dt_ns: int, n_ticks: int, *,
                 spin_ns: int = 200_000, stop: threading.Event | None = None, first_tick: int = 0):
        self.t0, self.dt, self.n_ticks = t0_mono_ns, dt_ns, n_ticks
        self.spin_ns = spin_ns
        self.stop = stop or threading.Event()
        self.n = first_tick               # a process that joins a running grid starts there
        self.missed = 0
        self.executed = 0
        #: per executed tick not yet folded (:meth:`fold`) into the histograms below
        self.period_error_ns = array("q")
        self.step_ns = array("q")
        self.tick_n = array("q")          #: index of every executed tick (period_error_ns, step_ns)
        self.missed_n = array("q")        #: missed deadlines so far, at every executed tick
        #: what the summary's percentiles come from: fixed memory however long the run
        self.period_error_hist, self.step_hist = LogHistogram(), LogHistogram()
        #: ticks skipped at the very end (the run was over before a next tick could run)
        self.trailing_skipped: list[int] = []
        self._work_start = 0

    def next(self) -> tuple[int, list[int]] | None:
        """Wait for the next tick; ``None`` when the run is over or stopped."""
        self.done()
        if self.n >= self.n_ticks or self.stop.is_set():
            return None
        now = time.monotonic_ns()
        skipped = []
        deadline = self.t0 + self.n * self.dt
        if now > deadline + self.dt // 2:              # too late for this tick: skip to the next
            late = (now - deadline - self.dt // 2) // self.dt + 1
            skipped = list(range(self.n, min(self.n + late, self.n_ticks)))
            self.missed += len(skipped)
            self.n += late
            if self.n >= self.n_ticks:
                self.trailing_skipped = skipped
                return None
            deadline = self.t0 + self.n * self.dt
        remaining = deadline - now
        if remaining > self.spin_ns:                   # sleep, then spin the last bit
            if self.stop.wait((remaining - self.spin_ns) / 1e9):
                return None
        while time.monotonic_ns() < deadline:
            pass
        woke = time.monotonic_ns()
        self.period_error_ns.append(woke - deadline)
        self._work_start = woke
        n = self.n
        self.tick_n.append(n)
        self.missed_n.append(self.missed)
        self.executed += 1
        self.n += 1
        return n, skipped

    def done(self) -> None:
        """The tick's work is done: its step time ends here (recording after it is not counted)."""
        if self._work_start:
            self.step_ns.append(time.monotonic_ns() - self._work_start)
            self._work_start = 0

    def next_deadline_ns(self) -> int:
        """Monotonic deadline of the next tick."""
        return self.t0 + self.n * self.dt

    def fold(self, end: int) -> None:
        """Move the first ``end`` executed ticks' figures into the histograms (they are recorded)."""
        self.period_error_hist.add(np.array(self.period_error_ns[:end], dtype=np.int64))
        self.step_hist.add(np.array(self.step_ns[:end], dtype=np.int64))
        for a in (self.period_error_ns, self.step_ns, self.tick_n, self.missed_n):
            del a[:end]

    def summary(self) -> dict[str, Any]:
        """Counts, and p50/p99/max of period error and step time [µs] (within 1.2 %, tdpc_net.histogram)."""
        self.fold(len(self.step_ns))
        # a tick stopped before its step ended has a period error only
        self.period_error_hist.add(np.array(self.period_error_ns, dtype=np.int64))
        for a in (self.period_error_ns, self.tick_n, self.missed_n):
            del a[:]
        ticks = self.executed + self.missed
        return {
            "ticks": ticks, "missed_deadlines": self.missed,
            "missed_fraction": self.missed / ticks if ticks else 0.0,
            "period_error_us": self.period_error_hist.summary(1e-3),
            "step_us": self.step_hist.summary(1e-3),
        }


def install_stop_handlers(stop: threading.Event) -> None:
    """SIGINT and SIGTERM set ``stop``; the loop ends at its next tick."""
    def handler(signum, frame):
        stop.set()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def join_tick(t0_real_ns: int, dt_ns: int, now_real_ns: int, margin_ns: int = 20_000_000) -> int:
    """The first tick a process can still make: 0 before the grid starts, else the next
    one at least ``margin_ns`` ahead (a process restarted into a running run)."""
    if now_real_ns + margin_ns <= t0_real_ns:
        return 0
    return -(-(now_real_ns + margin_ns - t0_real_ns) // dt_ns)


class StartService:
    """The launcher's side of ``start``: publish it, and answer a late joiner's query.

    A process restarted into a running run asks ``…/ctl/start`` (a Zenoh get)
    and joins the grid at its next tick (:func:`join_tick`).  The queryable's
    callback only replies with the frame it already holds.
    """

    def __init__(self, session: Any, keys: "Keys"):
        self.session, self.keys = session, keys
        self.frame: bytes | None = None
        self._pub = publisher(session, keys.ctl_start)
        self._queryable = session.declare_queryable(keys.ctl_start, self._answer)

    def _answer(self, query: Any) -> None:
        if self.frame is not None:
            query.reply(self.keys.ctl_start, self.frame)

    def start(self, *, dt_ns: int, n_ticks: int, playout_ticks: int, margin_s: float) -> int:
        """Publish the run's ``start``, its grid start ``margin_s`` ahead; returns ``t0`` [ns, realtime]."""
        t0 = time.time_ns() + int(margin_s * 1e9)
        body = {"cmd": "start", "t0_ns": t0, "dt_ns": dt_ns, "n_ticks": n_ticks, "playout_ticks": playout_ticks}
        self.frame = wire.encode("ctl", self.keys.session, 0, time.time_ns(), body)
        for _ in range(3):                   # idempotent: a process takes the first it sees
            self._pub.put(self.frame)
        return t0

    def close(self) -> None:
        self._queryable.undeclare()


def wait_for_start(inbox: Inbox, session: str, stop: threading.Event, timeout_s: float,
                   decode: Callable[..., Any], zsession: Any = None, key: str | None = None) -> dict | None:
    """Block until a valid ``start`` control message (or stop / timeout).

    With ``zsession`` and ``key``, also ask the launcher for it every 0.25 s:
    the start of a run already going on (the process was restarted).
    """
    deadline = time.monotonic() + timeout_s
    next_ask = time.monotonic()
    while not stop.is_set() and time.monotonic() < deadline:
        if zsession is not None and time.monotonic() >= next_ask:
            zsession.get(key, handler=lambda reply: reply.ok is not None and inbox.put(reply.ok.payload.to_bytes()),
                         timeout=1.0)
            next_ask = time.monotonic() + 0.25
        frame = inbox.get(0.05)
        if frame is None:
            continue
        try:
            env = decode(frame, session=session, kind="ctl")
        except ValueError:
            continue
        body = env.body
        if body.get("cmd") == "start":
            return body
    return None


def cpu_usage() -> dict[str, float]:
    """This process's CPU seconds and peak RSS so far."""
    import resource
    r = resource.getrusage(resource.RUSAGE_SELF)
    return {"cpu_user_s": r.ru_utime, "cpu_sys_s": r.ru_stime, "max_rss_mib": r.ru_maxrss / 1024}


#: a frame may be stamped this much before the grid start (clock reads, start margin)
STAMP_SLACK_NS = 2_000_000_000


# -- recording (tdpc_net.recording) ---------------------------------------------------------

def add_recording_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("recording")
    g.add_argument("--recording-id", metavar="ID",
                   help="Rerun recording id shared by every process of the run (default: the session name)")
    g.add_argument("--rrd", metavar="FILE", type=Path,
                   help="after the run, turn the spool into this Rerun recording (default <out>/<role>.rrd)")
    g.add_argument("--no-rrd", action="store_true",
                   help="write the spool <out>/<role>.spool only (the demo launcher records it)")
    g.add_argument("--incarnation", type=int, default=0, metavar="K",
                   help="a process restarted into a running run: its files are <out>/<role>.K.* (K ≥ 1)")


def file_stem(role: str, args: argparse.Namespace) -> str:
    """``<role>``, or ``<role>.K`` for the K-th restart of that process (``--incarnation``)."""
    k = getattr(args, "incarnation", 0)
    if k < 0:
        raise ValueError(f"--incarnation {k}: must be ≥ 0")
    return role if k == 0 else f"{role}.{k}"


def open_spool(out: Path, stem: str) -> Any:
    """This process's recording spool ``<out>/<stem>.spool`` (see :mod:`tdpc_net.spool`)."""
    from tdpc_net.spool import SpoolWriter
    return SpoolWriter(out / f"{stem}.spool")


def close_spool(spool: Any, args: argparse.Namespace, role: str, out: Path) -> None:
    """Close the spool; unless ``--no-rrd``, turn it into ``<out>/<stem>.rrd`` (or ``--rrd``)."""
    from tdpc_net import recording
    spool.close()
    if not args.no_rrd:
        error = recording.spool_to_rrd(spool.path, args.rrd or out / f"{file_stem(role, args)}.rrd",
                                       recording_id=args.recording_id or args.session)
        if error:
            log.error(f"{role}: {error}")


def close_recording(stream: Any, recorder: Any) -> str | None:
    """Send what is queued, flush the file (footer included) and close it.

    A sink that has gone (a live viewer closed mid-run: "gRPC connection
    severed") does not stop the others: the error is returned, not raised.
    """
    error = None
    try:
        recorder.drain()
        stream.flush()
    except RuntimeError as exc:
        error = f"recording: {exc}"
    finally:
        stream.disconnect()
    return error


#: a spool block write may start only this long before the next deadline (one costs 10–30 µs)
PUMP_MARGIN_NS = 300_000


def pump_until(recorder: Any, deadline_ns: int, margin_ns: int = PUMP_MARGIN_NS) -> None:
    """Write queued recording blocks while the next deadline is more than ``margin_ns`` away."""
    while recorder.pending and time.monotonic_ns() < deadline_ns - margin_ns:
        recorder.pump()


class TimingLog:
    """``/timing/<role>``: period error, step and recording time, missed deadlines so far — every
    executed tick, in blocks.

    The recording time (``record_s``) is what writing the spool cost after the
    tick's work; the loop calls :meth:`recorded` with it.
    """

    def __init__(self, recorder: Any, role: str, pacer: "Pacer", t0_real_ns: int, block_ticks: int):
        from tdpc_net.recording import TIMING_FIELDS
        self.recorder, self.pacer, self.t0_real_ns, self.block = recorder, pacer, t0_real_ns, block_ticks
        self.path = f"/timing/{role}"
        self.record_ns = array("q")       #: per tick not yet recorded
        self.record_hist = LogHistogram()
        recorder.names(self.path, TIMING_FIELDS)

    def recorded(self, ns: int) -> None:
        self.record_ns.append(ns)

    def record_summary_us(self) -> dict[str, float]:
        """p50/p99/max of the per-tick recording time [µs]."""
        self.record_hist.add(np.array(self.record_ns, dtype=np.int64))
        del self.record_ns[:]
        return self.record_hist.summary(1e-3)

    def queue(self, final: bool = False) -> None:
        p = self.pacer
        # ticks whose step and recording times are both known; at the end, a tick that
        # never reached the recording (stopped in its step) records 0
        end = len(p.step_ns) if final else min(len(p.step_ns), len(self.record_ns))
        if end < (1 if final else self.block):
            return
        ticks = np.array(p.tick_n[:end], dtype=np.int64)
        rec = np.zeros(end)
        got = np.array(self.record_ns[:end], dtype=np.int64)     # copies: the arrays shrink below
        rec[:got.size] = got / 1e9
        values = np.column_stack([np.array(p.period_error_ns[:end], dtype=np.float64) / 1e9,
                                  np.array(p.step_ns[:end], dtype=np.float64) / 1e9, rec,
                                  np.array(p.missed_n[:end], dtype=np.float64)])
        time_ns = ticks * p.dt
        self.recorder.queue(self.path, values, tick=ticks, time_ns=time_ns, wall_ns=self.t0_real_ns + time_ns)
        # recorded: only the histograms keep them now
        self.record_hist.add(got)
        del self.record_ns[:got.size]
        p.fold(end)


def block_ticks(dt_ns: int) -> int:
    """Rows per recording block: 0.1 s of ticks (what a SIGKILL may lose)."""
    return max(1, 100_000_000 // dt_ns)


def write_json(path: Path, obj: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(dumps(obj), encoding="utf-8")
    os.replace(tmp, path)


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    raise TypeError(repr(o))


def dumps(obj: Any) -> str:
    """JSON for stdout and the run files.

    JSON has no NaN or infinity: a missing number (NaN, e.g. the prediction error of a
    controller that predicts nothing) is written as ``null``; an infinite value (a
    disabled cap, ``inf`` in a scenario) as the string ``"inf"`` or ``"-inf"``, which
    ``float()`` reads back (docs/metrics.md).
    """
    def clean(x: Any) -> Any:
        if isinstance(x, (float, np.floating)) and not math.isfinite(x):
            return None if math.isnan(x) else str(float(x))
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x
    return json.dumps(clean(obj), default=_json_default)
