"""Slave arm + PI velocity loop + environment over one tick (docs/design.md §1.5, §3.15).

Continuous model, with the velocity command ``v_sd`` held over each tick::

    f_s     = f(x_s, v_s)                         (the environment, :mod:`tdpc_net.environment`)
    u       = K_p (v_sd − v_s) + K_i ξ,  ξ̇ = v_sd − v_s
    m_s v̇_s = u − f_s

:class:`SlavePlant` is the spring–damper in permanent contact, ``f_s = K x_s + B v_s``:
linear, so the state ``[x_s, v_s, ξ]`` augmented with ``I = ∫ f_s dt`` (reset
each tick) and the held ``v_sd`` has one matrix exponential for the exact map
over ΔT and the exact slave-port energy of the tick, ``v_sd·∫ f_s dt``.  The
sampled map from ``v_sd`` to ``f_s`` is third order: the ARX order of the paper's
eq. (9) (:mod:`tdpc_net.identification`).

:class:`ContactSlavePlant` is a wall or Hunt–Crossley contact: nonlinear (contact
begins and ends within a tick), integrated by classical Runge–Kutta over
sub-steps of at most :data:`SUBSTEP_S`, ``∫ f_s dt`` with it.

Both take a stiffness change between ticks (``set_K``, from ``environment.K_steps``).
"""

from __future__ import annotations

import math
from typing import Any

from . import environment
from .discretise import expm_rounded
from .port_energy import HeldVelocityWork
from .scenario import EnvironmentConfig, SlaveConfig

#: the longest Runge–Kutta sub-step of a contact plant [s]: 0.1 ms, 10 per tick at 1 kHz
SUBSTEP_S = 1e-4


class SlavePlant(HeldVelocityWork):
    """Slave arm in contact with a linear spring–damper, with its port energy."""

    def __init__(self, slave: SlaveConfig, env: EnvironmentConfig, dt_s: float):
        self._slave = slave
        self.K, self.B = env.K, env.B
        self.dt_s = dt_s
        self._maps: dict[float, tuple] = {}
        self._rows = self._map(self.K)
        self.x_s = 0.0
        self.v_s = 0.0
        self.xi = 0.0
        self.E_s_cont_J = 0.0
        self.impulse_Ns = 0.0           #: ∫ f_s dt over the last tick

    def _map(self, K: float) -> tuple:
        """The exact tick map at stiffness K (computed once per K)."""
        if K not in self._maps:
            s, B = self._slave, self.B
            m, kp, ki = s.mass_kg, s.Kp, s.Ki
            # z = [x_s, v_s, ξ, I, v_sd]
            A = [[0.0] * 5 for _ in range(5)]
            A[0][1] = 1.0
            A[1] = [-K / m, -(kp + B) / m, ki / m, 0.0, kp / m]
            A[2] = [0.0, -1.0, 0.0, 0.0, 1.0]
            A[3] = [K, B, 0.0, 0.0, 0.0]
            phi = expm_rounded(A, self.dt_s)
            keep = [0, 1, 2, 4]  # I enters at 0 each tick
            self._maps[K] = tuple(tuple(phi[r][c] for c in keep) for r in range(4))
        return self._maps[K]

    def set_K(self, K: float) -> None:
        """The stiffness from the next tick on (the deflection stays: the force steps with K)."""
        if K != self.K:
            self.K = K
            self._rows = self._map(K)

    @property
    def f_s_N(self) -> float:
        """Environment force at the current instant."""
        return self.K * self.x_s + self.B * self.v_s

    @property
    def in_contact(self) -> bool:
        return True

    def advance(self, v_sd_mps: float) -> None:
        """Integrate exactly over one tick with ``v_sd`` held.

        Keeps the tick's impulse ``∫ f_s dt`` in ``impulse_Ns`` and adds the
        slave-port energy ``v_sd·∫ f_s dt`` of the tick to ``E_s_cont_J``.
        """
        x, v, xi, u = self.x_s, self.v_s, self.xi, v_sd_mps
        (a0, a1, a2, a3), (b0, b1, b2, b3), (c0, c1, c2, c3), (d0, d1, d2, d3) = self._rows
        self.x_s = a0 * x + a1 * v + a2 * xi + a3 * u
        self.v_s = b0 * x + b1 * v + b2 * xi + b3 * u
        self.xi = c0 * x + c1 * v + c2 * xi + c3 * u
        I = self.impulse_Ns = d0 * x + d1 * v + d2 * xi + d3 * u
        self.E_s_cont_J += u * I


class ContactSlavePlant(HeldVelocityWork):
    """Slave arm against a nonlinear environment (wall, Hunt–Crossley), sub-stepped Runge–Kutta."""

    def __init__(self, slave: SlaveConfig, env: EnvironmentConfig, dt_s: float):
        self.m, self.kp, self.ki = slave.mass_kg, slave.Kp, slave.Ki
        self.model = environment.from_config(env)
        self.K = env.K
        self.dt_s = dt_s
        #: the smooth law a sub-step integrates, by the side it starts on: free space, in contact
        self._laws = (_free, self.model.contact_force_N)
        self.n_sub = max(1, math.ceil(dt_s / SUBSTEP_S - 1e-9))
        self.h_s = dt_s / self.n_sub
        self.x_s = 0.0
        self.v_s = 0.0
        self.xi = 0.0
        self.E_s_cont_J = 0.0
        self.impulse_Ns = 0.0           #: ∫ f_s dt over the last tick

    def set_K(self, K: float) -> None:
        if K != self.K:
            self.K = K
            self.model = self.model.with_K(K)
            self._laws = (_free, self.model.contact_force_N)

    @property
    def f_s_N(self) -> float:
        return self.model.force_N(self.x_s, self.v_s)

    @property
    def in_contact(self) -> bool:
        return self.model.in_contact(self.x_s)

    def _rk4(self, force, x: float, v: float, xi: float, u: float,
             h: float) -> tuple[float, float, float, float]:
        """One classical Runge–Kutta step of ``[x_s, v_s, ξ]`` and ``∫ f_s dt`` over ``h``, one force law."""
        m, kp, ki = self.m, self.kp, self.ki

        def rates(x: float, v: float, xi: float) -> tuple[float, float, float, float]:
            f = force(x, v)
            return v, (kp * (u - v) + ki * xi - f) / m, u - v, f        # ẋ, v̇, ξ̇, İ = f_s

        k1 = rates(x, v, xi)
        k2 = rates(x + 0.5 * h * k1[0], v + 0.5 * h * k1[1], xi + 0.5 * h * k1[2])
        k3 = rates(x + 0.5 * h * k2[0], v + 0.5 * h * k2[1], xi + 0.5 * h * k2[2])
        k4 = rates(x + h * k3[0], v + h * k3[1], xi + h * k3[2])
        w = h / 6.0
        return (x + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
                v + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
                xi + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
                w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]))

    def advance(self, v_sd_mps: float) -> None:
        """Integrate over one tick with ``v_sd`` held; ``∫ f_s dt`` in ``impulse_Ns``, ``v_sd·∫ f_s dt`` to ``E_s_cont_J``.

        Each sub-step integrates one smooth law — free space (f = 0) or the
        contact law continued across the surface — chosen by the side it starts
        on; a sub-step that ends on the other side is done again in two parts,
        split where it crosses (the secant of x), the second part with the
        other side's law.  No Runge–Kutta step straddles the kink.
        """
        u, h, surface, rk4, laws = v_sd_mps, self.h_s, self.model.wall_x_m, self._rk4, self._laws
        x, v, xi, I = self.x_s, self.v_s, self.xi, 0.0
        for _ in range(self.n_sub):
            side = 1 if x > surface else 0          # the index of its law
            x1, v1, xi1, dI = rk4(laws[side], x, v, xi, u, h)
            if (x1 > surface) != (side == 1):
                a = min(max((surface - x) / (x1 - x), 0.0), 1.0) * h
                xa, va, xia, dIa = rk4(laws[side], x, v, xi, u, a)
                x1, v1, xi1, dI = rk4(laws[1 - side], xa, va, xia, u, h - a)
                dI += dIa
            x, v, xi, I = x1, v1, xi1, I + dI
        self.x_s, self.v_s, self.xi = x, v, xi
        self.impulse_Ns = I
        self.E_s_cont_J += u * I


def _free(x_m: float, v_mps: float) -> float:
    """No force: free space."""
    return 0.0


def slave_plant(slave: SlaveConfig, env: EnvironmentConfig, dt_s: float) -> Any:
    """The plant of the scenario: a MuJoCo model (``slave.plant = mujoco``, :mod:`tdpc_net.mujoco_plant`), else
    the environment model's, exact where it is linear."""
    if slave.plant == "mujoco":
        from .mujoco_plant import MujocoSlavePlant      # MuJoCo is an optional extra
        return MujocoSlavePlant(slave, env, dt_s)
    linear = environment.from_config(env).linear
    return SlavePlant(slave, env, dt_s) if linear else ContactSlavePlant(slave, env, dt_s)
