"""Operator hand + master haptic device, discretised exactly (docs/design.md §1.5, §3.15).

Continuous model, with the displayed force ``f_m`` held over each tick (ZOH, the
force command of a sampled haptic device)::

    v_cmd(t) = a·sin(ωt),   x_cmd(t) = (a/ω)(1 − cos ωt)      (the paper's sine)
    f_h      = B_h (v_cmd − v_m) + K_h (x_cmd − x_m)
    m_m v̇_m  = f_h − f_m

For the sine, the state ``[x_m, v_m]`` is augmented with the exogenous
``[sin ωt, cos ωt, 1]`` and the held ``f_m``; one matrix exponential gives the
exact map over ΔT, so a tick costs a dozen multiplications.  Any other
command (:mod:`tdpc_net.excitation`) is taken as linear over each tick between
its samples at the tick's ends (a first-order hold of ``v_cmd`` and of
``x_cmd``), and the state is augmented with each one's value and slope: the
map is again exact, for that piecewise-linear command.  The network's
master-port energy ``∫ f_m v_m dt = f_m·(x_m(n+1) − x_m(n))`` is exact as well.
"""

from __future__ import annotations

import math

import numpy as np

from .discretise import expm_rounded
from .excitation import Excitation, Sine
from .port_energy import HeldForceWork
from .scenario import MasterConfig, OperatorConfig


class MasterPlant(HeldForceWork):
    """Operator + master device with its continuous-time port energy.

    Parameters
    ----------
    operator, master : the scenario sections.
    dt_s : sample time ΔT.
    """

    def __init__(self, operator: OperatorConfig, master: MasterConfig, dt_s: float):
        self.amplitude_mps = operator.amplitude_mps
        self.omega_rps = 2.0 * math.pi * operator.frequency_hz
        self.B_h = operator.B_h
        self.K_h = operator.K_h
        self.dt_s = dt_s
        m, a, w = master.mass_kg, self.amplitude_mps, self.omega_rps
        # z = [x_m, v_m, sin ωt, cos ωt, 1, f_m]
        A = np.zeros((6, 6))
        A[0, 1] = 1.0
        A[1] = [-self.K_h / m, -self.B_h / m, self.B_h * a / m,
                -self.K_h * a / (w * m), self.K_h * a / (w * m), -1.0 / m]
        A[2, 3] = w
        A[3, 2] = -w
        phi = expm_rounded(A.tolist(), dt_s)
        self._row_x, self._row_v = phi[0], phi[1]
        self.x_m = 0.0
        self.v_m = 0.0
        self.E_m_cont_J = 0.0
        self._sin, self._cos = 0.0, 1.0      # sin ωt, cos ωt at the current tick

    def sample(self, t_s: float) -> tuple[float, float, float, float, float]:
        """Start the tick at ``t_s``: (x_m, v_m, v_cmd, x_cmd, f_h) at that instant."""
        a, w = self.amplitude_mps, self.omega_rps
        self._sin, self._cos = math.sin(w * t_s), math.cos(w * t_s)
        v_cmd, x_cmd = a * self._sin, a / w * (1.0 - self._cos)
        x, v = self.x_m, self.v_m
        return x, v, v_cmd, x_cmd, self.B_h * (v_cmd - v) + self.K_h * (x_cmd - x)

    def advance(self, f_m_N: float) -> None:
        """Integrate exactly over the tick begun by :meth:`sample`, ``f_m`` held.

        Adds the master-port energy ``∫ f_m v_m dt`` of the tick to ``E_m_cont_J``.
        """
        s, c = self._sin, self._cos
        x, v = self.x_m, self.v_m
        rx, rv = self._row_x, self._row_v
        x1 = rx[0] * x + rx[1] * v + rx[2] * s + rx[3] * c + rx[4] + rx[5] * f_m_N
        v1 = rv[0] * x + rv[1] * v + rv[2] * s + rv[3] * c + rv[4] + rv[5] * f_m_N
        self.E_m_cont_J += f_m_N * (x1 - x)
        self.x_m, self.v_m = x1, v1


class HeldCommandMasterPlant(HeldForceWork):
    """Operator + master device for any command: ``v_cmd`` and ``x_cmd`` linear over each tick.

    ``z = [x_m, v_m, v_c, v̇_c, x_c, ẋ_c, f_m]``: ``v_c`` and ``x_c`` start the tick
    at the command's samples and move with the constant slopes to the next
    tick's, so the map over ΔT is one matrix exponential.
    """

    def __init__(self, operator: OperatorConfig, master: MasterConfig, dt_s: float, excitation: Excitation):
        self.excitation = excitation
        self.B_h, self.K_h, self.dt_s = operator.B_h, operator.K_h, dt_s
        m = master.mass_kg
        A = [[0.0] * 7 for _ in range(7)]
        A[0][1] = 1.0
        A[1] = [-self.K_h / m, -self.B_h / m, self.B_h / m, 0.0, self.K_h / m, 0.0, -1.0 / m]
        A[2][3] = 1.0
        A[4][5] = 1.0
        phi = expm_rounded(A, dt_s)
        self._row_x, self._row_v = phi[0], phi[1]
        self.x_m = 0.0
        self.v_m = 0.0
        self.E_m_cont_J = 0.0
        self._cmd = (0.0, 0.0, 0.0, 0.0)      # v_c, v̇_c, x_c, ẋ_c of the current tick

    def sample(self, t_s: float) -> tuple[float, float, float, float, float]:
        """Start the tick at ``t_s``: (x_m, v_m, v_cmd, x_cmd, f_h) at that instant."""
        ex, dt = self.excitation, self.dt_s
        v0, x0 = ex.v_cmd_mps(t_s), ex.x_cmd_m(t_s)
        v1, x1 = ex.v_cmd_mps(t_s + dt), ex.x_cmd_m(t_s + dt)
        self._cmd = (v0, (v1 - v0) / dt, x0, (x1 - x0) / dt)
        x, v = self.x_m, self.v_m
        return x, v, v0, x0, self.B_h * (v0 - v) + self.K_h * (x0 - x)

    def advance(self, f_m_N: float) -> None:
        """Integrate exactly over the tick begun by :meth:`sample`, ``f_m`` held; books ``∫ f_m v_m dt``."""
        vc, dvc, xc, dxc = self._cmd
        x, v = self.x_m, self.v_m
        rx, rv = self._row_x, self._row_v
        x1 = rx[0] * x + rx[1] * v + rx[2] * vc + rx[3] * dvc + rx[4] * xc + rx[5] * dxc + rx[6] * f_m_N
        v1 = rv[0] * x + rv[1] * v + rv[2] * vc + rv[3] * dvc + rv[4] * xc + rv[5] * dxc + rv[6] * f_m_N
        self.E_m_cont_J += f_m_N * (x1 - x)
        self.x_m, self.v_m = x1, v1


def master_plant(operator: OperatorConfig, master: MasterConfig, dt_s: float,
                 excitation: Excitation) -> MasterPlant | HeldCommandMasterPlant:
    """The plant of the scenario's command: the exact sine of the paper, or the held command of any other."""
    if isinstance(excitation, Sine):
        return MasterPlant(operator, master, dt_s)
    return HeldCommandMasterPlant(operator, master, dt_s, excitation)
