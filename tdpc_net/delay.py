"""Delay line of one network direction, on integer-nanosecond time.

A *delay model* maps a message's send stamp to its delivered copies, each
``(delay_ns, corrupt)``: ``()`` drops the message, one copy delays it, two
duplicate it; ``corrupt`` ≠ 0 means a bit of the copy is flipped in transit.
The line keeps messages in a heap ordered by due time (then by send order) and
delivers, at each tick, all that are due.  A corrupted copy is counted as
invalid and not delivered: the receivers' CRC (:mod:`tdpc_net.wire`) rejects
every single-bit flip, so this is exactly what a real receiver does with it.
:class:`ConstantDelay` is the paper's channel; the samplers of
:mod:`tdpc_net.profiles` are the netem-style ones.
"""

from __future__ import annotations

import heapq
from collections import deque
from typing import Any, Protocol


class DelayModel(Protocol):
    def sample(self, stamp_ns: int) -> tuple[tuple[int, int], ...]:
        """(delay_ns, corrupt) of each copy delivered for a message sent at ``stamp_ns``."""


class ConstantDelay:
    """Every message is delivered once, ``delay_s`` after it was sent."""

    #: due times increase with send times: a FIFO queue suffices (see DelayLine)
    fifo = True

    def __init__(self, delay_s: float):
        if not delay_s >= 0.0:
            raise ValueError(f"delay must be >= 0 s, got {delay_s!r}")
        self._copies = ((round(delay_s * 1e9), 0),)

    def sample(self, stamp_ns: int) -> tuple[tuple[int, int], ...]:
        return self._copies


class DelayLine:
    """One direction of the network: ``send`` now, ``deliver`` when due."""

    def __init__(self, model: DelayModel):
        self.model = model
        self._heap: list[tuple[int, int, Any]] = []
        # a model that promises one intact copy, due in send order, needs no heap
        self._fifo: deque[tuple[int, Any]] | None = deque() if getattr(model, "fifo", False) else None
        self._seq = 0
        self.n_sent = 0
        self.n_dropped = 0
        self.n_duplicated = 0
        self.n_invalid = 0
        self.n_delivered = 0

    def send(self, msg: Any, stamp_ns: int) -> None:
        self.n_sent += 1
        copies = self.model.sample(stamp_ns)
        if self._fifo is not None:
            self._fifo.append((stamp_ns + copies[0][0], msg))
            return
        if not copies:
            self.n_dropped += 1
        elif len(copies) > 1:
            self.n_duplicated += len(copies) - 1
        for delay_ns, corrupt in copies:
            heapq.heappush(self._heap, (stamp_ns + delay_ns, self._seq, None if corrupt else msg))
            self._seq += 1

    def deliver(self, now_ns: int) -> list[Any]:
        """Pop every message due at or before ``now_ns``, in due order."""
        if self._fifo is not None:
            q, out = self._fifo, []
            while q and q[0][0] <= now_ns:
                out.append(q.popleft()[1])
            self.n_delivered += len(out)
            return out
        heap = self._heap
        out = []
        while heap and heap[0][0] <= now_ns:
            msg = heapq.heappop(heap)[2]
            if msg is None:
                self.n_invalid += 1
            else:
                out.append(msg)
        self.n_delivered += len(out)
        return out

    def __len__(self) -> int:
        return len(self._fifo) if self._fifo is not None else len(self._heap)
