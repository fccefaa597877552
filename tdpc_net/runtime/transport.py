"""Zenoh for the processes of a run: configuration, the session's keys, inboxes, publishers.

* Zenoh: peer mode, multicast scouting off, explicit endpoints on 127.0.0.1 by
  default (``--connect``, ``--listen``, ``--mode``, ``--zenoh-config FILE.json5``).
* Keys (docs/design.md §2.2): ``tdpc/<session>/{fwd,bwd}/{tx,rx}``, liveliness tokens
  ``tdpc/<session>/alive/<role>``, control under ``tdpc/<session>/ctl/…``.
* Data messages wait in Zenoh's channel until the tick loop takes them (:class:`ChannelInbox`);
  the control callbacks only hand the payload to a queue (:class:`Inbox`).
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import random
import re
import socket
import time
from pathlib import Path
from typing import Any


ROLES = ("master", "slave", "relay")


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
        #: the device contract (docs/devices.md): the device's state in, the force to display out
        self.device_state, self.device_force = f"{base}/device/state", f"{base}/device/force"
        #: the live operator (docs/devices.md): the command's samples in, what the page shows out
        self.operator_intent, self.operator_display = f"{base}/operator/intent", f"{base}/operator/display"
        #: the robot contract (docs/devices.md): the arm's state in, the velocity command out, at the slave
        self.robot_state, self.robot_command = f"{base}/robot/state", f"{base}/robot/command"

    def alive(self, role: str) -> str:
        return f"{self.alive_prefix}/{role}"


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


def default_listen(conf: Any) -> list[str]:
    """Where a session listens when nobody said: 127.0.0.1 only, and over TLS when the
    configuration asks for client certificates — a plain TCP listener would let a peer
    without one in (docs/faults.md, "Who may connect")."""
    mtls = json.loads(conf.get_json("transport/link/tls/enable_mtls")) is True
    return ["tls/localhost:0"] if mtls else DEFAULT_LISTEN


def zenoh_config(args: argparse.Namespace):
    """The zenoh.Config of a process from its ``--zenoh-config``, ``--mode``, ``--listen``, ``--connect``.

    The hosts of a run come up in any order: the endpoints are retried as long as
    the process waits for its start (``--start-timeout``).
    """
    return session_config(file=args.zenoh_config, mode=args.mode, listen=args.listen, connect=args.connect,
                          connect_timeout_ms=int(1000 * getattr(args, "start_timeout", 30.0)))


#: Zenoh's runtime threads (``ZENOH_RUNTIME``, read when a process opens its first session): one
#: thread receives from every link.  Its default two handed each message between them: 3 % of a
#: core per process at 1 kHz (docs/runtime.md, "Where a tick's time goes").  A user's own
#: ``ZENOH_RUNTIME`` is kept.
ZENOH_RUNTIME = "(rx: (worker_threads: 1))"


#: how long a peer's open waits for other peers to appear [ms] (Zenoh's default: 500)
SCOUTING_DELAY_MS = 0


def session_config(*, file: Path | None, mode: str, listen: list[str] | None, connect: list[str],
                   connect_timeout_ms: int):
    """A zenoh.Config: the file (if any), then mode and endpoints; multicast scouting off.

    Without ``listen`` (and without a file that says where to listen) the session
    listens on an ephemeral port of 127.0.0.1 only, never on all interfaces.
    ``connect_timeout_ms`` −1 retries the connections for ever.  The open does not
    wait for peers (``scouting/delay`` 0, unless the file sets a delay).
    """
    os.environ.setdefault("ZENOH_RUNTIME", ZENOH_RUNTIME)    # before Zenoh starts its runtime
    import zenoh
    from .verbosity import start_zenoh_log
    start_zenoh_log()
    if file is not None:
        if not file.exists():
            raise FileNotFoundError(f"--zenoh-config {file}: no such file")
        conf = zenoh.Config.from_file(str(file))
        # Zenoh's own default listens on all interfaces: keep the file's endpoints
        # only when the file names some
        text = file.read_text(encoding="utf-8")
        file_listens = re.search(r"\blisten\b", text) is not None
        file_delays = re.search(r"\bdelay\b", text) is not None
    else:
        conf = zenoh.Config()
        file_listens = file_delays = False
    conf.insert_json5("scouting/multicast/enabled", "false")
    if not file_delays:
        # Zenoh waits 500 ms in every peer's open for peers to appear; a run's processes wait
        # for each other's liveliness tokens instead (docs/runtime.md, "One run")
        conf.insert_json5("scouting/delay", str(SCOUTING_DELAY_MS))
    conf.insert_json5("mode", json.dumps(mode))
    fault_detection(conf)
    listen = listen or (None if file_listens else default_listen(conf))
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    conf.insert_json5("connect/timeout_ms", str(connect_timeout_ms))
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


class ChannelInbox:
    """A subscriber whose samples wait in Zenoh's own FIFO channel until the loop takes them.

    No Python runs on Zenoh's threads for a data message (a callback would take the
    GIL from the paced thread for each one): the tick loop drains the channel with
    ``try_recv`` at its tick (docs/runtime.md, "Where a tick's time goes").  The
    channel holds ``capacity`` samples — over a minute at 1 kHz; a full one would hold
    up Zenoh's receiving thread rather than lose a message.
    """

    #: samples the channel holds before it holds up the link
    CAPACITY = 1 << 16
    #: how often :meth:`get` looks (it waits outside the paced loop only)
    POLL_S = 0.001

    def __init__(self, session: Any, key: str, capacity: int = CAPACITY):
        import zenoh
        self._sub = session.declare_subscriber(key, zenoh.handlers.FifoChannel(capacity))
        self._try_recv = self._sub.try_recv

    def drain(self) -> list[bytes]:
        out = []
        recv = self._try_recv
        while (sample := recv()) is not None:
            out.append(sample.payload.to_bytes())
        return out

    def get(self, timeout: float) -> bytes | None:
        """The next frame within ``timeout`` seconds, or None."""
        deadline = time.monotonic() + max(timeout, 0.0)
        while (sample := self._try_recv()) is None:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            time.sleep(min(left, self.POLL_S))
        return sample.payload.to_bytes()

    def undeclare(self) -> None:
        self._sub.undeclare()


def publisher(session: Any, key: str):
    """A publisher that never drops silently: congestion control BLOCK."""
    import zenoh
    return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK,
                                      express=True)


#: a frame may be stamped this much before the grid start (clock reads, start margin)
STAMP_SLACK_NS = 2_000_000_000


#: where Linux keeps the range it hands out ports from by itself (ports 0 and connections' local ends)
EPHEMERAL_RANGE_FILE = Path("/proc/sys/net/ipv4/ip_local_port_range")
#: the lowest port :func:`free_ports` hands out
LOWEST_FREE_PORT = 10_000


def ephemeral_range(file: Path = EPHEMERAL_RANGE_FILE) -> tuple[int, int]:
    """The kernel's ephemeral port range (lowest, highest); Linux's default where it cannot be read."""
    try:
        lo, hi = (int(x) for x in file.read_text().split())
    except (OSError, ValueError):
        return 32768, 60999
    return lo, hi


def free_ports(n: int, *, tries: int = 1000) -> list[int]:
    """n distinct free TCP ports of 127.0.0.1, outside the kernel's ephemeral range.

    The launcher hands these to its children, which bind them a second later.  A
    port from the ephemeral range could be taken in between by the kernel
    itself: by a session listening on port 0 (the launcher's own) or as the
    local end of a connection.  So the ports are drawn at random below
    (from :data:`LOWEST_FREE_PORT`) or above that range and each is bound once
    to check it is free; the chosen ones are held open together while chosen.
    Only another caller drawing the same port at the same moment can collide.

    Raises
    ------
    OSError
        No n free ports were found in ``tries`` draws.
    """
    lo, hi = ephemeral_range()
    pool = [*range(LOWEST_FREE_PORT, max(lo, LOWEST_FREE_PORT)), *range(max(hi + 1, LOWEST_FREE_PORT), 65536)]
    draw = random.SystemRandom()
    socks: list[socket.socket] = []
    try:
        for _ in range(tries):
            if len(socks) == n:
                break
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            try:
                # a port is bound on its own when no pool is left outside the ephemeral range
                s.bind(("127.0.0.1", draw.choice(pool) if len(pool) >= 16 * n else 0))
            except OSError:
                s.close()
                continue
            socks.append(s)
        if len(socks) < n:
            raise OSError(f"no {n} free TCP ports of 127.0.0.1 in {tries} draws from {len(pool)} ports")
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()
