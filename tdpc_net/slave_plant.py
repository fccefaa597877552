"""Slave arm + PI velocity loop + environment, discretised exactly (docs/design.md §1.5).

Continuous model, with the velocity command ``v_sd`` held over each tick::

    f_s     = K x_s + B v_s                       (environment, always in contact)
    u       = K_p (v_sd − v_s) + K_i ξ,  ξ̇ = v_sd − v_s
    m_s v̇_s = u − f_s

The state ``[x_s, v_s, ξ]`` is augmented with ``I = ∫ f_s dt`` (reset each tick)
and the held ``v_sd``; one matrix exponential gives the exact map over ΔT and
the exact slave-port energy of the tick, ``v_sd·∫ f_s dt``.  The sampled map
from ``v_sd`` to ``f_s`` is third order: the ARX order of the paper's eq. (9).
"""

from __future__ import annotations

import numpy as np

from .discretise import expm_rounded
from .scenario import EnvironmentConfig, SlaveConfig


class SlavePlant:
    """Slave arm in contact with the environment, with its port energy."""

    def __init__(self, slave: SlaveConfig, env: EnvironmentConfig, dt_s: float):
        m, kp, ki, K, B = slave.mass_kg, slave.Kp, slave.Ki, env.K, env.B
        self.K, self.B = K, B
        self.dt_s = dt_s
        # z = [x_s, v_s, ξ, I, v_sd]
        A = np.zeros((5, 5))
        A[0, 1] = 1.0
        A[1] = [-K / m, -(kp + B) / m, ki / m, 0.0, kp / m]
        A[2] = [0.0, -1.0, 0.0, 0.0, 1.0]
        A[3] = [K, B, 0.0, 0.0, 0.0]
        phi = expm_rounded(A, dt_s)
        keep = [0, 1, 2, 4]  # I enters at 0 each tick
        self._rows = tuple(tuple(phi[r][c] for c in keep) for r in range(4))
        self.x_s = 0.0
        self.v_s = 0.0
        self.xi = 0.0
        self.E_s_cont_J = 0.0

    @property
    def f_s_N(self) -> float:
        """Environment force at the current instant."""
        return self.K * self.x_s + self.B * self.v_s

    def advance(self, v_sd_mps: float) -> None:
        """Integrate exactly over one tick with ``v_sd`` held.

        Adds the slave-port energy ``∫ f_s v_sd dt`` of the tick to ``E_s_cont_J``.
        """
        x, v, xi, u = self.x_s, self.v_s, self.xi, v_sd_mps
        (a0, a1, a2, a3), (b0, b1, b2, b3), (c0, c1, c2, c3), (d0, d1, d2, d3) = self._rows
        self.x_s = a0 * x + a1 * v + a2 * xi + a3 * u
        self.v_s = b0 * x + b1 * v + b2 * xi + b3 * u
        self.xi = c0 * x + c1 * v + c2 * xi + c3 * u
        self.E_s_cont_J += u * (d0 * x + d1 * v + d2 * xi + d3 * u)
