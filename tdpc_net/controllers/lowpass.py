"""First-order low-pass filter for α_s (Section III-B, docs/design.md §1.4).

``y(n) = y(n−1) + a·(u(n) − y(n−1))`` with ``a = 1 − exp(−2π f_c ΔT)``: the
exact discretisation of ``τ ẏ = u − y`` for a held input, ``τ = 1/(2π f_c)``.
The paper's "filtered at 1 kHz" is above Nyquist at ΔT = 10 ms; the cutoff is a
parameter (10 Hz by default) and ``inf`` passes the input through unchanged.
"""

from __future__ import annotations

import math


class FirstOrderLowPass:
    def __init__(self, cutoff_hz: float, dt_s: float, y0: float = 0.0):
        self.a = 1.0 if math.isinf(cutoff_hz) else 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt_s)
        self.y = y0

    def step(self, u: float) -> float:
        if self.a == 1.0:       # inf: the input itself, not y + (u − y) rounded
            self.y = u
        else:
            self.y += self.a * (u - self.y)
        return self.y
