"""How a port's energy is counted: from the samples, or exactly for the held command (docs/design.md §3.14).

Both ports hold their output over the tick (ZOH): the master device the force
command ``f_m(n)``, the slave the velocity command ``v_sd(n)``.  The energy the
TDPN ledgers count (:class:`TdpnPort`, kept here because every core books one
for each port, whatever its controller) can be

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


class TdpnPort:
    """The TDPN ledger of one port: its energies and its observer; ``observe`` then ``book`` once per tick.

    ``E_in``, ``E_out``, ``W(n)`` and ``W⁺(n)`` as in :mod:`tdpc_net.controllers.tdpn`
    (Ryu, Artigas & Preusche 2010); every core keeps one per port, whatever its
    controller, and the TDPN's controllers correct against it.

    Parameters
    ----------
    dt_s : the sample time ΔT.
    exact : count each tick with the energy its held command exchanged
        (:mod:`tdpc_net.port_energy`), known a tick late: ``book`` then only
        holds the tick's sampled power as an estimate, and the core calls
        ``settle`` with the exact energy at the start of the next tick, before
        ``observe``.  ``E_in``, ``E_out`` (and the ``E_in`` sent) are then
        exact through the last settled tick, and monotone as before.
    """

    def __init__(self, dt_s: float, *, exact: bool = False):
        self.dt_s = dt_s
        self.exact = exact
        self.E_in_J = 0.0          # this port's input energy through the last booked tick
        self.E_out_J = 0.0         # this port's output energy through the last booked tick
        self.E_diss_J = 0.0        # energy its passivity controller dissipated
        self.E_in_remote_J = 0.0   # the other port's input energy, newest received
        self.E_out_remote_J = 0.0  # the other port's output energy, where it reports it (the slave does)
        self.W_plus_J = 0.0        # W⁺ of the last booked tick

    def receive(self, E_in_remote_J: float, E_out_remote_J: float = 0.0) -> None:
        """The other side's input (and output) energy arrived; each is monotone, so keep the largest."""
        if E_in_remote_J > self.E_in_remote_J:
            self.E_in_remote_J = E_in_remote_J
        if E_out_remote_J > self.E_out_remote_J:
            self.E_out_remote_J = E_out_remote_J

    def observe(self, P_W: float) -> float:
        """W(n) for the uncorrected into-network power ``P_W`` of this tick."""
        return self.E_in_remote_J - self.E_out_J - (self.dt_s * -P_W if P_W < 0.0 else 0.0)

    def settle(self, e_J: float) -> None:
        """Exact ledger: the last booked tick exchanged ``e_J`` (into the network), as measured now."""
        if e_J >= 0.0:
            self.E_in_J += e_J
        else:
            self.E_out_J -= e_J

    def book(self, P_W: float, dissipated_J: float) -> float:
        """Book tick n with its applied power ``P_W`` and the dissipation; return W⁺(n).

        An exact ledger books the energy at ``settle``; W⁺(n) counts the tick's
        output with its sampled estimate until then.
        """
        e = self.dt_s * P_W
        if self.exact:
            self.E_diss_J += dissipated_J
            self.W_plus_J = self.E_in_remote_J - self.E_out_J + (e if e < 0.0 else 0.0)
            return self.W_plus_J
        if e >= 0.0:
            self.E_in_J += e
        else:
            self.E_out_J -= e
        self.E_diss_J += dissipated_J
        self.W_plus_J = self.E_in_remote_J - self.E_out_J
        return self.W_plus_J


class HeldForceWork:
    """A master plant's exact port work of a tick, as its own model knows it: the held force over the travel."""

    def held_work_J(self, f_m_N: float, x_prev_m: float, x_m: float) -> float:
        """The work of the force held over the last tick: ``f_m·Δx_m`` (the port's exact ledger)."""
        return f_m_N * (x_m - x_prev_m)


class HeldVelocityWork:
    """A slave plant's exact port work of a tick, as its own model knows it: the held command against the force."""

    def held_work_J(self, v_sd_mps: float, impulse_Ns: float) -> float:
        """The work of the command held over the last tick against the force's integral: ``v_sd·∫ f_s dt``."""
        return v_sd_mps * impulse_Ns
