"""The slave arm as a robot process reports it: the slave's plant under the robot contract (docs/devices.md).

With ``[slave] robot = "external"`` the slave core reads the arm from a robot
process — a robot driver, a physics engine — instead of stepping its own plant.
:class:`ExternalRobot` has the plant's interface (``advance(v_sd)`` at a tick's end,
``x_s``, ``v_s``, ``f_s_N``, the port energy ``E_s_cont_J``) and is fed, before each
tick, the robot states that arrived (:meth:`ExternalRobot.take`).

Port energy.  The robot holds each velocity command until the next (a zero-order
hold on its own grid) and reports, with every reading, its running ``∫ f_s dt`` and
the slot whose command it held over the interval that ended there (``applied_n``);
the energy through the slave port between two readings is then exactly
``v_sd(applied_n)·(I_j − I_{j−1})``, whatever the robot's rate or the transport's
latency.  The slave books it from the reports and the commands it sent, and its
port's exact TDPN ledger books the same (:meth:`held_work_J`).  A robot that reports
its own running work ``∫ v·f_s dt`` (``work_J``) is booked by it instead: one that
runs the slave port's guard at its own steps (``controller.plant_rate_guard``: each
command carries ``allowance_J``, the master's input energy received; docs/design.md
§3.16) applies less than the command where the guard cuts.  No clock and no
network: the caller gives the tick and the states.
"""

from __future__ import annotations

from typing import Iterable

from .messages import RobotState
from .readings import ReportedPlant


class ExternalRobot(ReportedPlant):
    """The slave's plant when the robot is a process of its own (see the module docstring).

    Parameters
    ----------
    K : the environment's stiffness the scenario declares (recorded; the robot's is its own).
    dt_s : the slave's tick ΔT.
    timeout_s : no state for longer than this → :meth:`lost` (``slave.robot_timeout_s``).
    playout_ticks : D: the slot a tick m serves is m − D.
    """

    #: the slave core reads it at a tick's start, after :meth:`take` (a model is read after it advanced)
    reads_at_tick_start = True
    #: the guard at the plant's steps is the robot's: its commands carry the allowance
    guards_steps = True

    def __init__(self, K: float, dt_s: float, timeout_s: float, playout_ticks: int):
        super().__init__(dt_s, timeout_s)
        self.K, self.playout_ticks = K, playout_ticks
        self.x_s = self.v_s = 0.0
        self.f_s_N = 0.0
        self.in_contact = False
        self.E_s_cont_J = 0.0
        self.impulse_Ns = 0.0                     # ∫ f_s dt of the readings taken at the last tick
        self._I = 0.0                             # the robot's running ∫ f_s dt, as last reported
        self._W = 0.0                             # the robot's running ∫ v·f_s dt, as last reported
        self.allowance_J: float | None = None     # what the command sent last allows (None: no guard)
        self._m = 0

    @property
    def n_unknown_command(self) -> int:
        """Readings naming a command this slave did not send."""
        return self.sent.n_unknown

    def take(self, m: int, states: Iterable[tuple[int, RobotState]]) -> None:
        """Before tick ``m``: the readings ``(seq, state)`` that arrived, booked in sequence order."""
        self._m, impulse = m, 0.0
        for _, s in self.in_sequence(states):
            dI, self._I = s.impulse_Ns - self._I, s.impulse_Ns
            if s.work_J is None:                             # v_sd·∫ f_s dt, exact under the robot's ZOH
                work = self.sent.named(s.applied_n, m - self.playout_ticks) * dI
            else:                                            # the robot's own: what it applied
                work, self._W = s.work_J - self._W, s.work_J
            self.E_s_cont_J += work
            impulse += dI
            self.x_s, self.v_s, self.f_s_N, self.in_contact = s.x_s_m, s.v_s_mps, s.f_s_N, s.contact
            self._heard(m, work)
        self.impulse_Ns = impulse

    def restarted(self) -> None:
        """A new robot process took over: its sequence, its ``∫ f_s dt`` and its work start afresh."""
        super().restarted()
        self._I, self._W = 0.0, 0.0

    def held_work_J(self, v_sd_mps: float, impulse_Ns: float) -> float:
        """The port's work since the last call, from the readings (not ``v_sd·impulse``: the robot may have
        held another command over them)."""
        return self._drain_work_J()

    def set_K(self, K: float) -> None:
        self.K = K

    def advance(self, v_sd_mps: float, allowance_J: float | None = None) -> None:
        """End tick ``m``: ``v_sd`` is the command the slave sends for its slot (booked as readings come),
        ``allowance_J`` what it allows the robot's outputs (sent with it)."""
        self.allowance_J = allowance_J
        n = self._m - self.playout_ticks
        if n >= 0:
            self.sent.put(n, v_sd_mps)
