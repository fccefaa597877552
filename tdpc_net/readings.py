"""The readings a plant process of its own reports, taken in sequence (docs/devices.md).

The master's device (:mod:`tdpc_net.device`) and the slave's robot
(:mod:`tdpc_net.robot`) number their readings; the process that takes them books
them in sequence order, counts what came out of order (older than the newest
taken: stale, dropped) and what never came (gaps), and starts afresh when a new
process takes over.  No clock and no network.
"""

from __future__ import annotations

from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")


class SequencedReadings:
    """The sequence bookkeeping of a reported plant: ``n_stale``, ``n_gaps``, the newest sequence number."""

    def __init__(self) -> None:
        self._seq = -1                # the newest reading's sequence number taken
        self.n_stale = 0              # readings older than the newest (reordered), dropped
        self.n_gaps = 0               # readings that never arrived (sequence gaps)

    def in_sequence(self, readings: Iterable[tuple[int, T]]) -> Iterator[tuple[int, T]]:
        """``(seq, reading)`` newer than any taken, in sequence order; the others counted."""
        for seq, reading in sorted(readings, key=lambda item: item[0]):
            if seq <= self._seq:
                self.n_stale += 1
                continue
            if self._seq >= 0 and seq > self._seq + 1:
                self.n_gaps += seq - self._seq - 1
            self._seq = seq
            yield seq, reading

    def restart_sequence(self) -> None:
        """A new process took over: its numbering starts afresh."""
        self._seq = -1
