"""Liveliness: which of a run's other processes are there (docs/design.md §2.2, docs/faults.md)."""

from __future__ import annotations

import queue
import threading
import time
from typing import Any

from .transport import Keys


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


class LauncherWatch:
    """Ends this process's run when the launcher that started it is gone (docs/faults.md).

    A demo's children are started ``--supervised``: the launcher holds a liveliness token
    for the whole run.  Once it was seen and is gone while the run's other processes are
    still there — the launcher was killed, or its host or link died — ``stop`` is set, so
    that the loop ends as on SIGTERM: its last ticks recorded, its report written, its
    spool closed, for ``tdpc-net report --spools``.  A process cut off from *every* peer
    (it was frozen, its own link died) loses every token at once, the launcher's among
    them: it waits up to :attr:`CUT_OFF_S` for the launcher to come back with the others.
    The callback only records and hands the judgement to a timer.
    """

    #: after the launcher's token went, how long the others may take to go too (all at once: cut off)
    SETTLE_S = 0.2
    #: how long a process cut off from every peer waits for the launcher's token to come back
    CUT_OFF_S = 10.0

    def __init__(self, session: Any, keys: "Keys", stop: threading.Event, report: dict[str, Any], *, me: str):
        import zenoh
        self._put = zenoh.SampleKind.PUT
        self.stop, self.report, self.me = stop, report, me
        self.alive: set[str] = set()
        self.seen = False
        self._gone_at: float | None = None
        self._sub = session.liveliness().declare_subscriber(f"{keys.alive_prefix}/*", self._callback, history=True)

    def _callback(self, sample: Any) -> None:
        role = str(sample.key_expr).rsplit("/", 1)[-1]
        if role == self.me:
            return
        if sample.kind == self._put:
            self.alive.add(role)
            if role == "launcher":
                self.seen, self._gone_at = True, None
        else:
            self.alive.discard(role)
            if role == "launcher" and self.seen:
                self._gone_at = time.monotonic()
                self._later(self.SETTLE_S)

    def _later(self, delay_s: float) -> None:
        timer = threading.Timer(delay_s, self._judge)
        timer.daemon = True
        timer.start()

    def _judge(self) -> None:
        gone_at = self._gone_at
        if gone_at is None or self.stop.is_set():        # back, or the run ends anyway
            return
        if self.alive or time.monotonic() - gone_at >= self.CUT_OFF_S:
            self.report.setdefault("launcher_lost_wall_ns", time.time_ns())
            self.stop.set()
        else:                                            # cut off from everyone: wait for them
            self._later(0.5)

    def close(self) -> None:
        self._sub.undeclare()
