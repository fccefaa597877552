"""How a port's energy is counted: from the samples, or exactly for the held command (docs/design.md §3.14).

Both ports hold their output over the tick (ZOH): the master device the force
command ``f_m(n)``, the slave the velocity command ``v_sd(n)``.  The energy the
TDPN ledgers count (:class:`tdpc_net.tdpn.TdpnPort`) can be

* **sampled** — ``ΔT·f(n)·v(n)``, the product at the sample instant, known at
  once; the paper's (eq. 19) and every ledger's before this option;
* **exact** — the energy the held command really exchanged over the tick,
  known one tick later from two samples:

      master:  f_m(n)·(x_m(n+1) − x_m(n))              (the device's encoder; exact for a held force)
      slave:   ΔT·v_sd(n)·(f_s(n) + f_s(n+1))/2        (trapezoid of the force sensor)

The two differ by what the hold does between the samples.  At a stiff contact
the hold is active — Colgate & Schenkel's condition for a passive sampled
display of a stiffness K with damping B, ``b > K·ΔT/2 + B`` with ``b`` the
physical damping at the device, fails — and a ledger of samples can read the
network as absorbing while the continuous energy runs away.  ``derived``
counts exactly where that condition fails and from the samples where it holds.
"""

from __future__ import annotations

#: the values of ``controller.port_energy``
SAMPLED, EXACT, DERIVED = "sampled", "exact", "derived"
MODES = (SAMPLED, EXACT, DERIVED)


def sampled_hold_passive(*, b_Nspm: float, K: float, B: float, dt_s: float) -> bool:
    """Colgate & Schenkel's condition for a passive sampled display: ``b > K·ΔT/2 + B``.

    Parameters
    ----------
    b_Nspm : physical damping at the device [N·s/m] (here the hand's, ``operator.B_h``).
    K, B : stiffness [N/m] and damping [N·s/m] of the environment the device displays.
    dt_s : sample time ΔT [s].
    """
    return b_Nspm > K * dt_s / 2.0 + B


def counts_exactly(mode: str, *, b_Nspm: float, K: float, B: float, dt_s: float) -> bool:
    """Whether the ledgers count the exact held-command energy under ``mode`` (one of :data:`MODES`)."""
    if mode == EXACT:
        return True
    if mode == SAMPLED:
        return False
    if mode == DERIVED:
        return not sampled_hold_passive(b_Nspm=b_Nspm, K=K, B=B, dt_s=dt_s)
    raise ValueError(f"port energy {mode!r}: choose one of {', '.join(MODES)}")
