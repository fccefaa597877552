"""Wave variables (Niemeyer & Slotine 1991, 2004) for the master's and the slave's causality.

With wave impedance ``b`` [N·s/m], a port with force ``F`` and velocity ``ẋ``
has the waves::

    u = (F + b·ẋ)/√(2b)        (forward, master → slave)
    v = (F − b·ẋ)/√(2b)        (backward, slave → master)

and the power it puts into the channel is ``F·ẋ = ½u² − ½v²`` at every
instant, so a channel that only delays the waves stores ``½∫u² + ½∫v²`` in
flight and is passive for *any constant* delay.  Here (docs/design.md §1.1 signs):

* master (impedance causality: ``v_m`` in, ``f_md`` out), with the newest
  backward wave ``v``:  ``f_md = b·v_m + √(2b)·v``,  ``u = √(2b)·v_m + v``;
* slave (admittance causality: ``f_s`` measured, ``v_sd`` out), with the
  forward wave ``u`` of its slot:  ``v_sd = (√(2b)·u − f_s)/b``,
  ``v = √(2/b)·f_s − u``.

Sampled, the identity holds tick by tick: ``ΔT·f_md·v_m = ΔT·(½u² − ½v²)``
at the master and ``ΔT·f_s·v_sd = ΔT·(½u² − ½v²)`` at the slave, so the
packet-indexed network energy is the energy of the waves in flight — as long
as every wave is used exactly once.  A wave used twice (a lost or late packet
whose slot holds the previous one, or two backward waves arriving in one
master tick) breaks that: see ``docs/comparison.md``.  The cores pass each
received wave through a first-order low-pass (``wave.filter_hz``,
gain ≤ 1, so it cannot add energy): without it the sampled loop is unstable
even at zero delay (docs/design.md).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from .interface import MasterControl, SlaveCommand, SlaveControl
from .lowpass import FirstOrderLowPass

if TYPE_CHECKING:
    from ..messages import BackwardPacket, ForwardPacket
    from ..scenario import Scenario
    from ..port_energy import TdpnPort


def master(b_Nspm: float, v_m_mps: float, v_sqrtW: float) -> tuple[float, float]:
    """(f_md [N], u [√W]) at the master from its velocity and the received backward wave."""
    r = math.sqrt(2.0 * b_Nspm)
    return b_Nspm * v_m_mps + r * v_sqrtW, r * v_m_mps + v_sqrtW


def slave(b_Nspm: float, u_sqrtW: float, f_s_N: float) -> tuple[float, float]:
    """(v_sd [m/s], v [√W]) at the slave from the received forward wave and the measured force."""
    return (math.sqrt(2.0 * b_Nspm) * u_sqrtW - f_s_N) / b_Nspm, math.sqrt(2.0 / b_Nspm) * f_s_N - u_sqrtW


class WaveMaster(MasterControl):
    """The master of the wave controller: displays the wave-transformed force, sends the wave u."""

    def __init__(self, scenario: Scenario):
        w = scenario.wave
        self.b_Nspm = w.b_Nspm
        self.filter = FirstOrderLowPass(w.filter_hz, scenario.timing.dt_s)
        self.v_rx_sqrtW = 0.0               # newest backward wave received
        self._v_used_sqrtW = 0.0            # the same after the filter, as used

    @property
    def v_used_sqrtW(self) -> float:
        return self._v_used_sqrtW

    def receive(self, j: int, pkt: BackwardPacket, E_s_J: float) -> None:
        self.v_rx_sqrtW = pkt.prev_v_sqrtW

    def step(self, n: int, v_m: float, newest_n: int, port: TdpnPort, tick: Any) -> None:
        v = self._v_used_sqrtW = self.filter.step(self.v_rx_sqrtW)
        f_md, u = master(self.b_Nspm, v_m, v)
        tick.f_md_N, tick.P_m_W, tick.u_sqrtW, tick.v_sqrtW = f_md, f_md * v_m, u, v

    def safe(self, n: int, newest_n: int, port: TdpnPort) -> float:
        # nothing flows: the held wave and its filter start afresh
        self.v_rx_sqrtW = self._v_used_sqrtW = self.filter.y = 0.0
        return 0.0


class WaveSlave(SlaveControl):
    """The slave of the wave controller: ``v_sd`` from the forward wave of its slot and the measured f_s."""

    def __init__(self, scenario: Scenario):
        w = scenario.wave
        self.b_Nspm = w.b_Nspm
        self.filter = FirstOrderLowPass(w.filter_hz, scenario.timing.dt_s)
        self.u_sqrtW = 0.0                  # forward wave of the applied packet
        self.v_sqrtW = 0.0                  # backward wave of the last slot

    @property
    def wave_out_sqrtW(self) -> float:
        return self.v_sqrtW

    def apply(self, pkt: ForwardPacket) -> None:
        self.u_sqrtW = pkt.u_sqrtW

    def command(self, f_s: float, v_m: float, v_pc: float, port: TdpnPort) -> SlaveCommand:
        u = self.filter.step(self.u_sqrtW)
        v_sd, self.v_sqrtW = slave(self.b_Nspm, u, f_s)
        return SlaveCommand(v_sd_mps=v_sd, u_sqrtW=u)

    def safe(self) -> None:
        # nothing flows, and no held wave survives it
        self.u_sqrtW = self.v_sqrtW = self.filter.y = 0.0
