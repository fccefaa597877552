"""Delay line of one network direction, on integer-nanosecond time.

A *delay model* maps a message's send stamp to the delays of its delivered
copies: ``()`` drops it, one value delays it, several duplicate it.  The line
keeps messages in a heap ordered by due time (then by send order) and
delivers, at each tick, all that are due.  :class:`ConstantDelay` is the
paper's channel; the netem-style profiles of ``netem_profiles/`` are further
delay models with the same ``sample`` method.
"""

from __future__ import annotations

import heapq
from typing import Any, Protocol


class DelayModel(Protocol):
    def sample(self, stamp_ns: int) -> tuple[int, ...]:
        """Delays [ns] of the copies delivered for a message sent at ``stamp_ns``."""


class ConstantDelay:
    """Every message is delivered once, ``delay_s`` after it was sent."""

    def __init__(self, delay_s: float):
        if not delay_s >= 0.0:
            raise ValueError(f"delay must be >= 0 s, got {delay_s!r}")
        self._delays = (round(delay_s * 1e9),)

    def sample(self, stamp_ns: int) -> tuple[int, ...]:
        return self._delays


class DelayLine:
    """One direction of the network: ``send`` now, ``deliver`` when due."""

    def __init__(self, model: DelayModel):
        self.model = model
        self._heap: list[tuple[int, int, Any]] = []
        self._seq = 0
        self.n_sent = 0
        self.n_dropped = 0
        self.n_delivered = 0

    def send(self, msg: Any, stamp_ns: int) -> None:
        self.n_sent += 1
        delays = self.model.sample(stamp_ns)
        if not delays:
            self.n_dropped += 1
        for d in delays:
            heapq.heappush(self._heap, (stamp_ns + d, self._seq, msg))
            self._seq += 1

    def deliver(self, now_ns: int) -> list[Any]:
        """Pop every message due at or before ``now_ns``, in due order."""
        heap = self._heap
        out = []
        while heap and heap[0][0] <= now_ns:
            out.append(heapq.heappop(heap)[2])
        self.n_delivered += len(out)
        return out

    def __len__(self) -> int:
        return len(self._heap)
