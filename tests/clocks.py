"""A scripted monotonic clock for the runtime's unit tests: time moves only when told."""

from __future__ import annotations

import threading


class ScriptedClock:
    """Stands in for :class:`tdpc_net.runtime.pacing.MonotonicClock`.

    ``wait_until`` jumps to the deadline plus the next programmed wake-up lateness
    (``late_ns``, 0 when none is left); ``work(ns)`` is time spent in a tick.
    """

    def __init__(self, t_ns: int = 0):
        self.t_ns = t_ns
        self.late_ns: list[int] = []
        self.waits = 0

    def now_ns(self) -> int:
        return self.t_ns

    def wait_until(self, deadline_ns: int, stop: threading.Event, spin_ns: int) -> bool:
        self.waits += 1
        if stop.is_set():
            return True
        self.t_ns = max(self.t_ns, deadline_ns) + (self.late_ns.pop(0) if self.late_ns else 0)
        return False

    def work(self, ns: int) -> None:
        self.t_ns += ns
