"""A plant that a process of its own reports: its readings in sequence, what was sent for them to name.

The master's device (:mod:`tdpc_net.device`) and the slave's robot
(:mod:`tdpc_net.robot`) number their readings, and each reading names the slot
whose command (a force, a velocity) the process held over the interval that ended
there (docs/devices.md).  The process that takes them books them in sequence order,
counts what came out of order (older than the newest taken: stale, dropped) and
what never came (gaps), looks up the command each reading names among those it
sent (:class:`SentHistory`), books the port's work it makes, calls the plant lost
when it is silent for its timeout, and starts afresh when a new process takes
over (:class:`ReportedPlant`).  No clock and no network.
"""

from __future__ import annotations

import math
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")

#: commands kept for the readings to name (slots); far more than a plant process lags
HISTORY = 4096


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


class SentHistory:
    """The command sent for each of the last :data:`HISTORY` slots, for the readings to name."""

    def __init__(self) -> None:
        self._values = [0.0] * HISTORY    # the command of slot n, at n mod HISTORY
        self.n_unknown = 0                # readings naming a slot not sent yet, or forgotten

    def put(self, slot: int, value: float) -> None:
        self._values[slot % HISTORY] = value

    def named(self, applied: int, current: int) -> float:
        """The command sent for slot ``applied`` when slot ``current`` is the one being sent: 0 before any,
        and 0, counted, for a slot not sent yet (``applied ≥ current``) or older than the history."""
        if applied < 0:
            return 0.0
        if applied >= current or current - applied > HISTORY:
            self.n_unknown += 1
            return 0.0
        return self._values[applied % HISTORY]


class ReportedPlant(SequencedReadings):
    """What a reported plant's taker keeps beside the sequence: the commands sent, the port's work booked
    since the last :meth:`held_work_J`, when it was last heard, and its restarts.

    Parameters
    ----------
    dt_s : the taker's tick ΔT.
    timeout_s : no reading for longer than this → :meth:`lost`.
    """

    def __init__(self, dt_s: float, timeout_s: float):
        super().__init__()
        self.dt_s = dt_s
        #: ticks without a reading after which the plant is lost
        self.timeout_ticks = max(1, math.ceil(timeout_s / dt_s - 1e-9))
        self.sent = SentHistory()
        self._work_J = 0.0            # booked since the last held_work_J
        self.heard_tick = 0           # the tick the newest reading was taken at
        self.n_states = 0             # readings booked
        self.n_restarts = 0           # new processes taken over (``restarted``)

    def _heard(self, tick: int, work_J: float) -> None:
        """One reading booked at ``tick``, the port's work it makes."""
        self._work_J += work_J
        self.heard_tick = tick
        self.n_states += 1

    def restarted(self) -> None:
        """A new process took over: its sequence starts afresh."""
        self.restart_sequence()
        self.n_restarts += 1

    def lost(self, tick: int) -> bool:
        """No reading for longer than the timeout at ``tick``."""
        return tick - self.heard_tick > self.timeout_ticks

    def _drain_work_J(self) -> float:
        """The port's work booked since the last call."""
        work, self._work_J = self._work_J, 0.0
        return work
