"""``ptdpc-anchored``: the paper's predictive TDPC, passive on the measured energy (docs/design.md §3.13).

Two parts, each doing one job:

* **Transparency — the predictive Table I on a re-anchored observer.**  The
  master's observer is eq. (20) as the paper's, re-anchored each time a slot's
  measured report arrives: every reported slot counts with its measured
  slave-port energy, exactly what ``W_true`` counts, and only the slots still in
  flight with the prediction::

      W⁺(n−1) = E_m(n−1) − E_s(j−1) − ΔT·Σ_{j ≤ i ≤ n−1} f̂_s(i)·v̂_sd(i)

  (``E_m``, ``E_s`` the packet-indexed port energies, ``j`` the newest reported
  slot, ``v̂_sd`` the command the slave is expected to apply: below).  A prediction that erred shows as a step of W⁺ when its slot is
  reported, and Table I (rows 1–6) answers it like any other debt: dissipated at
  once within the caps, carried otherwise, never forgotten.  The loop guard and
  the derived limits (:mod:`tdpc_net.limits`) are on.
* **The guarantee — a TDPN two-port split on the measured energies.**  After
  Table I, each port's output is limited by the input energy the other port
  has reported (:mod:`tdpc_net.controllers.tdpn`): the master's ``f_m·v_m < 0`` by the
  slave's input energy received, the slave's ``f_s·v_sd > 0`` — of the command
  as the master corrected it — by the master's.  Each guard cancels at most its
  port's output, so it needs no cap of its own.
* **The master foresees the slave's guard.**  It runs the slave's rule on its
  own prediction (f̂_s for f_s, the slave's reported and predicted output, its
  own input energy) and books the command the slave will apply, ``v̂_sd``, so
  that Table I does not dissipate a second time what the slave's guard pays.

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
    from ..messages import BackwardPacket
    from ..scenario import Scenario
    from ..port_energy import TdpnPort


class AnchoredMaster(PredictiveMaster):
    """Table I rows 1–6 on the re-anchored observer, then the master port's TDPN guard."""

    def __init__(self, scenario: Scenario):
        super().__init__(scenario, WITH_DERIVATIVE)
        cap = self._mask + 1
        self._S_hat = [0.0] * cap      # ΔT·Σ_{i≤n} f̂_s(i)·v_sd(i) as booked, by slot
        self._S_hat_J = 0.0
        self._error_J = 0.0            # booked − measured slave-port energy over the reported slots
        self._O_hat = [0.0] * cap      # the slave's output energy through slot n, as predicted
        self._O_hat_J = 0.0
        self._O_offset_J = 0.0         # measured − predicted slave output over the reported slots
        self._v_sd_n = (-1, 0.0)       # (n, the command the slave is expected to apply in slot n)
        self._reported: int | None = None   # the newest reported slot j, until step

    def receive(self, j: int, pkt: BackwardPacket, E_s_J: float) -> None:
        super().receive(j, pkt, E_s_J)
        error = (self._S_hat[(j - 1) & self._mask] if j >= 1 else 0.0) - E_s_J
        self.observer.W_plus_J += error - self._error_J      # the slots ≤ j−1 as measured
        self._error_J = error
        self._reported = j

    @property
    def expected_v_sd_mps(self) -> float:
        """The command the slave is expected to apply in the last stepped slot, after its own guard."""
        return self._v_sd_n[1]

    def _rebook(self, i: int, booked: float, applied: float) -> None:
        """Nothing to rebook: a reported slot counts with its measured energy (``receive``)."""

    def step(self, n: int, v_m: float, newest_n: int, port: TdpnPort, tick: Any) -> None:
        super().step(n, v_m, newest_n, port, tick)
        dt = self.dt_s
        P = (tick.f_md_N + tick.f_pc_N) * v_m              # the master port after Table I
        if P < 0.0:                                        # an output: the TDPN guard may act
            W = port.observe(P)
            if W < 0.0:
                _, f_extra, _ = output_correction(W, P, v_m, self.eps_v2, inf, dt)
                if f_extra:
                    tick.f_pc_N += f_extra
                    tick.alpha_m = tick.f_pc_N / v_m
                    tick.W_plus_J = self.observer.W_plus_J = tick.W_plus_J + dt * f_extra * v_m
        if self._reported is not None:    # the slave's output energy as its ledger counts it:
            # slots ≤ j−1, or ≤ j−2 where a slot's exact energy is settled a tick late
            last = self._reported - (2 if port.exact else 1)
            self._O_offset_J = port.E_out_remote_J - (self._O_hat[last & self._mask] if last >= 0 else 0.0)
            self._reported = None
        # what the slave's guard will make of the command, with f̂_s for its f_s
        f_hat, v_cmd = tick.f_hat_N, v_m - tick.v_pc_mps
        P_s = -f_hat * v_cmd
        v_extra = 0.0
        if P_s < 0.0:
            W_s = port.E_in_J - (self._O_hat_J + self._O_offset_J) + dt * P_s
            if W_s < 0.0:
                _, v_extra, _ = output_correction(W_s, P_s, f_hat, self.eps_f2, inf, dt)
                if v_extra:
                    tick.W_plus_J = self.observer.W_plus_J = tick.W_plus_J + dt * v_extra * f_hat
        self._v_sd_n = (n, v_cmd - v_extra)

    def book(self, n: int, f_hat: float, v_sd: float, newest_n: int) -> None:
        if self._v_sd_n[0] == n:          # stepped: the command as the slave's guard will leave it
            v_sd = self._v_sd_n[1]
        super().book(n, f_hat, v_sd, newest_n)
        e = self.dt_s * f_hat * v_sd
        self._S_hat_J += e
        self._S_hat[n & self._mask] = self._S_hat_J
        if e > 0.0:
            self._O_hat_J += e
        self._O_hat[n & self._mask] = self._O_hat_J


def anchored_slave(scenario: Scenario) -> TdpnSlave:
    """The slave side: the TDPN's on the command as the master corrected it, uncapped."""
    return TdpnSlave(scenario, v_pc_max_mps=inf)
