"""Slot-indexed history of the master: a ring buffer with contiguous windows.

The master keeps, for every slot index j (docs/design.md §1.2), the best-known slave
force f_s(j) and velocity command v_sd(j).  A slot first holds what the master
expects (its prediction, the v_sd it sent) and is overwritten by what the slave
reports.  Each value is written twice, at ``j mod C`` and ``j mod C + C``, so any
window of up to ``C`` consecutive slots is one contiguous numpy view, which the
predictor filters without a copy.  Slots never written read as 0: the plant
starts at rest.
"""

from __future__ import annotations

from array import array

import numpy as np


class SlotHistory:
    """Ring buffer of floats indexed by (possibly negative) slot number."""

    def __init__(self, capacity: int):
        if capacity < 8 or capacity & (capacity - 1):
            raise ValueError(f"history capacity must be a power of two >= 8, got {capacity}")
        self.capacity = capacity
        #: slot j lives at ``buf[j & mask]``; hot loops read it directly
        self.mask = capacity - 1
        self.buf = array("d", bytes(16 * capacity))
        self._np = np.frombuffer(self.buf, dtype=float)

    def __getitem__(self, j: int) -> float:
        return self.buf[j & self.mask]

    def __setitem__(self, j: int, value: float) -> None:
        i = j & self.mask
        self.buf[i] = value
        self.buf[i + self.capacity] = value

    def window(self, first: int, length: int) -> np.ndarray:
        """Slots ``first … first+length−1`` as one contiguous view (do not write to it)."""
        if length > self.capacity:
            raise ValueError(f"window of {length} slots exceeds history capacity {self.capacity}")
        i = first & self.mask
        return self._np[i:i + length]


def next_pow2(n: int) -> int:
    return 1 << max(3, (n - 1).bit_length())
