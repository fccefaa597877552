"""``ptdpc-anchored``: the paper's predictive TDPC, passive on the measured energy (docs/design.md §3.13).

Two parts, each doing one job:

* **Transparency — the predictive Table I on a re-anchored observer.**  The
  master's observer is eq. (20) as the paper's, re-anchored each time a slot's
  measured report arrives: every reported slot counts with its measured
  slave-port energy, exactly what ``W_true`` counts, and only the slots still in
  flight with the prediction::

      W⁺(n−1) = E_m(n−1) − E_s(j−1) − ΔT·Σ_{j ≤ i ≤ n−1} f̂_s(i)·v_sd(i)

  (``E_m``, ``E_s`` the packet-indexed port energies, ``j`` the newest reported
  slot).  A prediction that erred shows as a step of W⁺ when its slot is
  reported, and Table I (rows 1–6) answers it like any other debt: dissipated at
  once within the caps, carried otherwise, never forgotten.  The loop guard and
  the derived limits (:mod:`tdpc_net.limits`) are on.
* **The guarantee — a TDPN two-port split on the measured energies.**  After
  Table I, each port's output is limited by the input energy the other port
  has reported (:mod:`tdpc_net.tdpn`): the master's ``f_m·v_m < 0`` by the
  slave's input energy received, the slave's ``f_s·v_sd > 0`` — of the command
  as the master corrected it — by the master's.  Each guard cancels at most its
  port's output, so it needs no cap of its own.

With both guards, ``W_true`` of every slot is at least the input energies still
in flight, ≥ 0, less only what a denominator guard (``eps_v2``, ``eps_f2``)
declined to correct.
"""

from __future__ import annotations

from math import inf
from typing import TYPE_CHECKING, Any

from .ptdpc import PredictiveMaster
from .table1 import WITH_DERIVATIVE
from .tdpn import TdpnSlave, output_correction

if TYPE_CHECKING:
    from .messages import BackwardPacket
    from .scenario import Scenario
    from .tdpn import TdpnPort


class AnchoredMaster(PredictiveMaster):
    """Table I rows 1–6 on the re-anchored observer, then the master port's TDPN guard."""

    def __init__(self, scenario: Scenario):
        super().__init__(scenario, WITH_DERIVATIVE)
        self._S_hat = [0.0] * (self._mask + 1)   # ΔT·Σ_{i≤n} f̂_s(i)·v_sd(i) as booked, by slot
        self._S_hat_J = 0.0
        self._error_J = 0.0     # booked − measured slave-port energy over the reported slots

    def receive(self, j: int, pkt: BackwardPacket, E_s_J: float) -> None:
        super().receive(j, pkt, E_s_J)
        error = (self._S_hat[(j - 1) & self._mask] if j >= 1 else 0.0) - E_s_J
        self.observer.W_plus_J += error - self._error_J      # the slots ≤ j−1 as measured
        self._error_J = error

    def _rebook(self, i: int, booked: float, applied: float) -> None:
        """Nothing to rebook: a reported slot counts with its measured energy (``receive``)."""

    def step(self, n: int, v_m: float, newest_n: int, port: TdpnPort, tick: Any) -> None:
        super().step(n, v_m, newest_n, port, tick)
        P = (tick.f_md_N + tick.f_pc_N) * v_m              # the master port after Table I
        W = port.observe(P)
        _, f_extra, _ = output_correction(W, P, v_m, self.eps_v2, inf, self.dt_s)
        if f_extra:
            tick.f_pc_N += f_extra
            tick.alpha_m = tick.f_pc_N / v_m
            tick.W_plus_J = self.observer.W_plus_J = tick.W_plus_J + self.dt_s * f_extra * v_m

    def book(self, n: int, f_hat: float, v_sd: float, newest_n: int) -> None:
        super().book(n, f_hat, v_sd, newest_n)
        self._S_hat_J += self.dt_s * f_hat * v_sd
        self._S_hat[n & self._mask] = self._S_hat_J


def anchored_slave(scenario: Scenario) -> TdpnSlave:
    """The slave side: the TDPN's on the command as the master corrected it, uncapped."""
    return TdpnSlave(scenario, v_pc_max_mps=inf)
