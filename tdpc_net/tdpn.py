"""One port of the Time Delay Power Network (TDPN): energy exchanged across the channel.

Ryu, Artigas & Preusche (2010), "A passive bilateral control scheme for a
teleoperator with time-varying communication delay", with the into-network
signs of docs/design.md §1.1.  Each side splits its port power into the monotone
energies it put into the network and took out of it::

    E_in(n)  = ΔT·Σ_{i≤n} max( P(i), 0)
    E_out(n) = ΔT·Σ_{i≤n} max(−P(i), 0)

sends ``E_in`` along with its data, and keeps its own observer::

    W(n) = E_in,remote(n) − E_out(n−1) − ΔT·max(−P'(n), 0)          (observed)
    W⁺(n) = W(n) + E_diss(n)                                         (corrected)

with ``P'`` the port power before the correction and ``E_diss(n)`` the energy
its passivity controller dissipates at tick n: only when the port outputs
(P' < 0) and W(n) < 0, ``E_diss = min(−W(n), ΔT·|P'|)`` — it cancels at most
the output, never turns the port into an input.  The output of this port can
never exceed the energy that entered at the other port and has arrived: the
network, whatever its delay or loss, is passive.  ``E_in,remote`` is the
newest value received and only ever grows (a lost or reordered message leaves
the older, smaller value: safe).

Written with the powers as applied, ``W⁺ = E_in,remote − E_out`` is the
textbook ``E_in,remote − E_out' + E_diss`` (``E_out'`` summing the
uncorrected outputs), since a correction only ever reduces an output.  A debt
left by a guard or a cap is carried until the other side's input energy
arrives; it is never repaid by damping the port into an input.
"""

from __future__ import annotations


class TdpnPort:
    """The energies of one port and its observer; ``observe`` then ``book`` once per tick.

    Parameters
    ----------
    dt_s : the sample time ΔT.
    """

    def __init__(self, dt_s: float):
        self.dt_s = dt_s
        self.E_in_J = 0.0          # this port's input energy through the last booked tick
        self.E_out_J = 0.0         # this port's output energy through the last booked tick
        self.E_diss_J = 0.0        # energy its passivity controller dissipated
        self.E_in_remote_J = 0.0   # the other port's input energy, newest received
        self.W_plus_J = 0.0        # W⁺ of the last booked tick

    def receive(self, E_in_remote_J: float) -> None:
        """The other side's input energy arrived; it is monotone, so keep the largest."""
        if E_in_remote_J > self.E_in_remote_J:
            self.E_in_remote_J = E_in_remote_J

    def observe(self, P_W: float) -> float:
        """W(n) for the uncorrected into-network power ``P_W`` of this tick."""
        return self.E_in_remote_J - self.E_out_J - (self.dt_s * -P_W if P_W < 0.0 else 0.0)

    def book(self, P_W: float, dissipated_J: float) -> float:
        """Book tick n with its applied power ``P_W`` and the dissipation; return W⁺(n)."""
        e = self.dt_s * P_W
        if e >= 0.0:
            self.E_in_J += e
        else:
            self.E_out_J -= e
        self.E_diss_J += dissipated_J
        self.W_plus_J = self.E_in_remote_J - self.E_out_J
        return self.W_plus_J
