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
