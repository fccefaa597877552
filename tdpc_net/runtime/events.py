"""The launcher's events: the summary's list of texts, each stamped with the realtime clock when it happened.

A demo's faults, restarts and stops are written as text (``fault: slave exited
with signal 9 at t = 4.00 s``) into the summary's ``events``; the stamps put
the same events on the recording's ``time`` and ``wall`` timelines
(:func:`tdpc_net.io.rerun_writer.queue_run_events`).
"""

from __future__ import annotations

import time
from typing import Callable, Iterable


class EventLog(list):
    """A list of event texts (it is the summary's ``events``) that stamps each on arrival.

    Parameters
    ----------
    clock_ns : the realtime clock [ns since the epoch]; injectable for tests.
    """

    def __init__(self, clock_ns: Callable[[], int] = time.time_ns):
        super().__init__()
        self._clock_ns = clock_ns
        self.stamps_ns: list[int] = []

    def append(self, text: str) -> None:
        super().append(text)
        self.stamps_ns.append(self._clock_ns())

    def extend(self, texts: Iterable[str]) -> None:
        for text in texts:
            self.append(text)

    def timed(self) -> list[tuple[int, str]]:
        """(stamp [ns, realtime], text) of every event, in the order they happened."""
        return list(zip(self.stamps_ns, self))
