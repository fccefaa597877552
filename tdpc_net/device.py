"""The master device as a process of its own reports it: the master's plant under the device contract.

With ``[master] device = "external"`` (docs/devices.md) the master core reads the
handle from a device process instead of integrating its own operator and device
model (:mod:`tdpc_net.master_plant`).  :class:`ExternalDevice` has the model's
interface — ``sample(t_s)`` at the tick's start, ``advance(f_m)`` at its end, the
port energy ``E_m_cont_J`` — and is fed, before each tick, the device states that
arrived (:meth:`ExternalDevice.take`).

Port energy.  A device holds each force it is sent until the next one (a
zero-order hold on its own grid) and reports, with every reading, which force it
held over the interval that ended there (``applied_n``).  So the energy that
crossed the port between two readings is exactly ``f_m(applied_n)·(x_j − x_{j−1})``,
whatever the device's rate or the transport's delay, and the master books it from
the reported positions and the forces it sent.  A reading that never arrived
(a gap in the device's sequence) merges two intervals: the newer one's force is
booked over both, and the gap is counted.

The command the scenario describes (``v_cmd``, ``x_cmd``) is recorded beside the
device's reading: it is what the emulated device's operator follows
(``tdpc-net device``), and for any other device only what the scenario says.
No clock and no network: the caller gives the tick and the states.
"""

from __future__ import annotations

import math
from typing import Iterable

from .excitation import Excitation
from .messages import DeviceState
from .readings import ReportedPlant

class ExternalDevice(ReportedPlant):
    """The master's plant when the device is a process of its own (see the module docstring).

    Parameters
    ----------
    excitation : the scenario's command, recorded as ``v_cmd``/``x_cmd``.
    dt_s : the master's tick ΔT.
    timeout_s : no state for longer than this → :meth:`lost` (``master.device_timeout_s``).
    """

    def __init__(self, excitation: Excitation, dt_s: float, timeout_s: float):
        super().__init__(dt_s, timeout_s)
        self.excitation = excitation
        self.x_m = 0.0
        self.v_m = 0.0
        self.f_h_N = math.nan
        self.E_m_cont_J = 0.0
        self._n = 0                               # the current tick

    @property
    def n_unknown_force(self) -> int:
        """Readings naming a force this master did not send."""
        return self.sent.n_unknown

    def take(self, n: int, states: Iterable[tuple[int, DeviceState]]) -> None:
        """Before tick ``n``: the readings ``(seq, state)`` that arrived, booked in sequence order."""
        self._n = n
        for _, s in self.in_sequence(states):
            # f_m·Δx_m, exact under the device's ZOH (0 before any force: the travel to where a new device
            # starts books nothing)
            work = self.sent.named(s.applied_n, n) * (s.x_m_m - self.x_m)
            self.E_m_cont_J += work
            self.x_m, self.v_m, self.f_h_N = s.x_m_m, s.v_m_mps, s.f_h_N
            self._heard(n, work)

    def held_work_J(self, f_m_N: float, x_prev_m: float, x_m: float) -> float:
        """The port's work since the last call, from the readings: the forces the device says it displayed
        (not ``f_m_N``, which it may have displayed later), over the travel it reported."""
        return self._drain_work_J()

    def sample(self, t_s: float) -> tuple[float, float, float, float, float]:
        """Start the tick: (x_m, v_m, v_cmd, x_cmd, f_h) — the newest reading, the scenario's command."""
        ex = self.excitation
        return self.x_m, self.v_m, ex.v_cmd_mps(t_s), ex.x_cmd_m(t_s), self.f_h_N

    def advance(self, f_m_N: float) -> None:
        """End the tick: ``f_m`` is what the master sends for tick n (its energy is booked as readings come)."""
        self.sent.put(self._n, f_m_N)
