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
received wave through a first-order low-pass (``controller.wave_filter_hz``,
gain ≤ 1, so it cannot add energy): without it the sampled loop is unstable
even at zero delay (docs/design.md).
"""

from __future__ import annotations

import math


def master(b_Nspm: float, v_m_mps: float, v_sqrtW: float) -> tuple[float, float]:
    """(f_md [N], u [√W]) at the master from its velocity and the received backward wave."""
    r = math.sqrt(2.0 * b_Nspm)
    return b_Nspm * v_m_mps + r * v_sqrtW, r * v_m_mps + v_sqrtW


def slave(b_Nspm: float, u_sqrtW: float, f_s_N: float) -> tuple[float, float]:
    """(v_sd [m/s], v [√W]) at the slave from the received forward wave and the measured force."""
    return (math.sqrt(2.0 * b_Nspm) * u_sqrtW - f_s_N) / b_Nspm, math.sqrt(2.0 / b_Nspm) * f_s_N - u_sqrtW
