"""The predictive TDPC of the paper: estimator, k-step prediction, observer and Table I.

:class:`PredictiveMaster` is the master side of ``none``, ``tdpa``, ``ptdpc`` and
``ptdpc-deriv`` (they differ only in which Table I rows act, :class:`tdpc_net.controllers.table1.Rows`);
:class:`CommandSlave` their slave side, which applies ``v_sd = v_m − v_PC`` as the
master computed it.  One master tick (docs/design.md §1.2–1.4):

1. each new slot's report updates the Kalman estimator with the pair the slave
   really applied (eq. 18), and rebooks the observer where the slave held
   another command than the one booked;
2. ``f̂_s(n)`` is predicted k steps ahead from the newest measured slot, saturated;
3. the observer gives ``W(n)`` (eq. 20); the Table I row, the guards, the α_s
   filter, the loop guard (off unless ``controller.loop_gain_max`` is set,
   docs/design.md §3.13) and the caps give ``f_PC`` (eq. 23) and ``v_PC``
   (eq. 24), and the correction *as applied* is booked into ``W⁺(n)``.
"""

from __future__ import annotations

from math import inf
from typing import TYPE_CHECKING, Any

from .interface import MasterControl, SlaveControl
from .estimator import RandomWalkKalman
from ..history import SlotHistory, next_pow2
from .lowpass import FirstOrderLowPass
from .observer import PassivityObserver
from .predictor import ArxPredictor
from .table1 import Rows, alphas, table1

if TYPE_CHECKING:
    from ..messages import BackwardPacket
    from ..scenario import Scenario
    from ..port_energy import TdpnPort


class PredictiveMaster(MasterControl):
    """The master side of the Table I family; ``rows`` says which rows act.

    Parameters
    ----------
    scenario : estimator, predictor, controller guards, limits (``Scenario.limits``) and filter, ΔT.
    rows : the Table I rows that act.
    """

    def __init__(self, scenario: Scenario, rows: Rows):
        dt = self.dt_s = scenario.timing.dt_s
        c = scenario.controller
        self.rows = rows
        self.eps_v2, self.eps_f2 = c.eps_v2, c.eps_f2
        self.alpha_m_max = scenario.master.mass_kg / dt    # α_m·ΔT/m_m: the master loop's gain
        lim = scenario.limits
        self.f_pc_max_N, self.v_pc_max_mps, self.loop_gain_max = lim.f_pc_max_N, lim.v_pc_max_mps, lim.loop_gain_max
        e = scenario.estimator
        self.kf = RandomWalkKalman(e.theta0, e.P0, scenario.R1_per_tick, e.R2)
        self.predictor = ArxPredictor(lim.f_max_N)
        self.observer = PassivityObserver(dt)
        self.alpha_s_filter = FirstOrderLowPass(scenario.alpha_s_cutoff_hz, dt)
        cap = next_pow2(scenario.predictor.history_ticks)
        self.f_hist = SlotHistory(cap)      # best-known f_s per slot
        self.v_hist = SlotHistory(cap)      # best-known applied v_sd per slot
        self._fhat_ring = [0.0] * cap       # f̂_s(j) as booked by the observer
        self._measured = bytearray(cap)     # 1 where f_hist holds a measurement
        self._mask = cap - 1
        self.max_horizon = cap - 4
        self.n_truncated = 0                # ticks whose horizon exceeded the history
        self.n_rebooked = 0                 # slots the slave applied differently than booked

    @property
    def theta(self) -> tuple[float, ...]:
        return self.kf.theta

    def receive(self, j: int, pkt: BackwardPacket, E_s_J: float) -> None:
        f_s = pkt.f_s_N
        self.f_hist[j] = f_s
        booked = self.v_hist[j - 1]
        if j >= 1 and pkt.prev_v_sd_mps != booked:   # the slave held another command
            self._rebook(j - 1, booked, pkt.prev_v_sd_mps)
            self.n_rebooked += 1
        self.v_hist[j - 1] = pkt.prev_v_sd_mps
        mask, meas = self._mask, self._measured
        meas[j & mask] = 1
        if ((j < 1 or meas[(j - 1) & mask]) and (j < 2 or meas[(j - 2) & mask])
                and (j < 3 or meas[(j - 3) & mask])):
            fb, vb = self.f_hist.buf, self.v_hist.buf
            i1, i2, i3 = (j - 1) & mask, (j - 2) & mask, (j - 3) & mask
            psi = (-fb[i1], -fb[i2], -fb[i3], vb[i1], vb[i2], vb[i3])   # ψ(j), eq. (9)
            self.kf.update(psi, f_s)

    def _rebook(self, i: int, booked: float, applied: float) -> None:
        """Slot ``i`` was applied with ``applied``, not the ``booked`` command: the observer books it so."""
        self.observer.rebook(self._fhat_ring[i & self._mask], booked, applied)

    def step(self, n: int, v_m: float, newest_n: int, port: TdpnPort, tick: Any) -> None:
        dt = self.dt_s
        f_md = tick.f_md_N
        # k-step prediction from the newest measured slot (Section III-B)
        j0 = newest_n
        if n - j0 > self.max_horizon:
            j0 = n - self.max_horizon
            self.n_truncated += 1
        f_raw = self.predictor.predict_raw(self.kf.theta, self.f_hist, self.v_hist, j0, n)
        f_hat = self.predictor.saturate(f_raw)

        # observer, eq. (20) with into-network powers (docs/design.md §1.1)
        P_m = f_md * v_m                           # (25)
        P_s = -f_hat * v_m                         # (26), into the network, before correction
        Wp = self.observer.W_plus_J
        W = self.observer.observe(P_m, P_s)

        # Table I, guards, α_s filter, caps
        row = table1(self.rows, W, Wp, P_m, P_s, dt)
        a_m, a_s_req, guarded = alphas(row, v_m * v_m, f_hat * f_hat, dt, self.eps_v2, self.eps_f2)
        a_s = self.alpha_s_filter.step(a_s_req)
        if self.loop_gain_max != inf:      # the inner loop v_PC → f̂_s → v_PC below 1
            g = abs(self.kf.theta[3])                    # γ1: f̂_s per unit v_sd one slot before
            if a_s * g > self.loop_gain_max:
                a_s = self.loop_gain_max / g
            if a_m > self.loop_gain_max * self.alpha_m_max:   # and the device's own, α_m·ΔT/m_m
                a_m = self.loop_gain_max * self.alpha_m_max
        f_pc = clamp(a_m * v_m, self.f_pc_max_N)          # (23)
        v_pc = clamp(a_s * f_hat, self.v_pc_max_mps)      # (24)
        if f_pc != a_m * v_m:
            a_m = f_pc / v_m
        if v_pc != a_s * f_hat:
            a_s = v_pc / f_hat
        tick.W_plus_J = self.observer.correct(W, f_pc * v_m + v_pc * f_hat)
        tick.f_pc_N, tick.v_pc_mps, tick.P_m_W, tick.P_s_W, tick.W_J = f_pc, v_pc, P_m, P_s, W
        tick.W_table_J, tick.case, tick.clipped, tick.guarded = W + row.E_m_J + row.E_s_J, row.case, row.clipped, guarded
        tick.alpha_m, tick.alpha_s_req, tick.alpha_s = a_m, a_s_req, a_s
        tick.f_hat_N, tick.f_hat_raw_N, tick.horizon = f_hat, f_raw, n - j0

    def book(self, n: int, f_hat: float, v_sd: float, newest_n: int) -> None:
        """Slot n's expectations, kept until the slave reports."""
        i, cap = n & self._mask, self._mask + 1
        if n > newest_n:
            fb = self.f_hist.buf
            fb[i] = fb[i + cap] = f_hat
            self._measured[i] = 0
        vb = self.v_hist.buf
        vb[i] = vb[i + cap] = v_sd
        self._fhat_ring[i] = f_hat

    def safe(self, n: int, newest_n: int, port: TdpnPort) -> float:
        W = self.observer.observe(0.0, 0.0)
        self.observer.correct(W, 0.0)
        return W

    def skip(self, n: int, P_m: float, P_s: float, port: TdpnPort) -> float:
        W = self.observer.observe(P_m, P_s)
        self.observer.correct(W, 0.0)
        return W


class CommandSlave(SlaveControl):
    """The slave side of the Table I family: ``v_sd = v_m − v_PC`` as the master sent it."""

    def __init__(self, scenario: Scenario):
        pass


def clamp(x: float, lim: float) -> float:
    """``x`` limited to ±``lim``."""
    return lim if x > lim else -lim if x < -lim else x
