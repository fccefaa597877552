"""Passivity observer of the network 2-port, eq. (20) as read in docs/design.md §1.1.

Energies in joules, both port powers counted *into* the network::

    W(n)  = W⁺(n−1) + ΔT·(P_m(n) + P_s(n))                     (20), observed
    W⁺(n) = W(n) + ΔT·(α_m(n)·v_m(n)² + α_s(n)·f̂_s(n)²)       (20), corrected

with ``P_m = f_md·v_m`` and ``P_s = −f̂_s·v_m`` (the slave-port power *before*
the correction; the α terms add the correction exactly once, as applied).
"""

from __future__ import annotations


class PassivityObserver:
    """Holds W⁺; ``observe`` gives W(n), ``correct`` books the applied dissipation."""

    def __init__(self, dt_s: float, W0_J: float = 0.0):
        self.dt_s = dt_s
        self.W_plus_J = W0_J  # W⁺(n−1) until ``correct`` is called for tick n

    def observe(self, P_m_W: float, P_s_W: float) -> float:
        """W(n) = W⁺(n−1) + ΔT·(P_m + P_s)."""
        return self.W_plus_J + self.dt_s * (P_m_W + P_s_W)

    def correct(self, W_J: float, dissipated_W: float) -> float:
        """W⁺(n) = W(n) + ΔT·(α_m v_m² + α_s f̂_s²); ``dissipated_W`` is that bracket."""
        self.W_plus_J = W_J + self.dt_s * dissipated_W
        return self.W_plus_J

    def rebook(self, f_hat_N: float, v_sd_booked_mps: float, v_sd_applied_mps: float) -> None:
        """The slave applied another command than the one booked for a past slot.

        Replace that slot's slave-port term −ΔT·f̂·v_sd(booked) by −ΔT·f̂·v_sd(applied):
        the observer books what really happened at the port (docs/design.md §1.2).
        """
        self.W_plus_J -= self.dt_s * f_hat_N * (v_sd_applied_mps - v_sd_booked_mps)
