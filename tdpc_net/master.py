"""The master core: operator + master device + the whole predictive TDPC.

One call of :meth:`MasterCore.step` is one master tick n (docs/design.md §1.2, §2.1):

1. sample the device, ``v_m(n)``;
2. fold in the backward packets that arrived: the displayed force
   ``f_md(n)`` is the newest measured ``f_s``; each new slot updates the
   Kalman estimator with the pair the slave really applied (eq. 18);
3. predict ``f̂_s(n)`` k steps ahead from the newest measured slot, saturated;
4. observe ``W(n)`` (eq. 20), choose the Table I row, guard, filter α_s,
   cap, and book the correction *as applied* into ``W⁺(n)``;
5. display ``f_m = f_md + f_PC`` (eq. 23) and send packet n with
   ``v_PC(n) = α_s(n)·f̂_s(n)`` (eq. 24);
6. advance the device to tick n+1.

:meth:`MasterCore.safe` is the tick while a peer is gone (docs/design.md §2.2): no
network force on the device, no packet, nothing booked that did not
flow.  :meth:`MasterCore.slave_restarted` rebases the slave's port energy
when a new slave process takes over.

The controllers ``tdpn`` and ``wave`` replace steps 3–5: ``tdpn`` keeps the
master port of the Time Delay Power Network (:mod:`tdpc_net.tdpn`; impedance
correction α_m against the slave's received input energy, the slave runs its
own port) and ``wave`` displays the wave-transformed force and sends the wave
(:mod:`tdpc_net.wave`).  Neither runs the estimator or predictor (``f_hat`` is
0).  Every controller books the master port's TDPN energies and sends its
input energy, so that any run can be read with the TDPN's eyes.

No clock and no network: the caller gives ``n`` and the inbox.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

from . import wave
from .estimator import RandomWalkKalman
from .history import SlotHistory, next_pow2
from .lowpass import FirstOrderLowPass
from .master_plant import MasterPlant
from .messages import BackwardPacket, ForwardPacket
from .observer import PassivityObserver
from .predictor import ArxPredictor
from .scenario import PREDICTIVE, Scenario
from .table1 import alphas, table1
from .tdpn import TdpnPort


class MasterTick(NamedTuple):
    """Everything worth logging about one master tick (SI units in the names)."""

    n: int
    t_s: float
    v_cmd_mps: float
    x_m_m: float
    v_m_mps: float
    f_h_N: float
    f_md_N: float
    f_hat_N: float            #: saturated prediction f̂_s(n)
    f_hat_raw_N: float        #: before saturation
    horizon: int              #: k = n − newest measured slot
    P_m_W: float
    P_s_W: float
    W_J: float                #: W(n), before the correction
    W_plus_J: float           #: W⁺(n), after the correction as applied
    W_table_J: float          #: what the Table I row alone would leave (no guard/filter/cap)
    case: int                 #: Table I row 1..6, 0 none, −1 W < 0 and no row
    clipped: bool             #: the row asked for α < 0
    guarded: bool             #: a denominator guard vetoed an action
    alpha_m: float            #: applied α_m [N·s/m]
    alpha_s_req: float        #: α_s asked by the row, before the low-pass
    alpha_s: float            #: applied α_s [m/(N·s)] after filter and cap
    f_pc_N: float
    v_pc_mps: float
    v_sd_mps: float           #: v_m − v_PC, the command sent in packet n
    f_m_N: float              #: force displayed on the device, f_md + f_PC
    E_m_cont_J: float         #: ∫ f_m v_m dt up to t_n
    E_m_J: float              #: ΔT·Σ_{i≤n} f_m(i)·v_m(i), packet-indexed master-port energy
    W_true_J: float           #: confirmed network energy up to slot ``W_true_n``
    W_true_n: int
    th_b1: float
    th_b2: float
    th_b3: float
    th_g1: float
    th_g2: float
    th_g3: float
    skipped: bool             #: a missed deadline: no packet sent, no correction (see ``skip``)
    safe: bool               #: a peer is gone: safe state, no packet, no network force (see ``safe``)
    E_in_m_J: float          #: master-port input energy ΔT·Σ max(f_m v_m, 0) (TDPN, every controller)
    E_out_m_J: float         #: master-port output energy ΔT·Σ max(−f_m v_m, 0)
    E_diss_m_J: float        #: energy dissipated by the master's correction, ΔT·Σ f_PC·v_m
    E_in_s_rx_J: float       #: the slave's input energy, newest received (the TDPN master's budget)
    u_sqrtW: float           #: forward wave sent (``wave``), √W
    v_sqrtW: float           #: backward wave used this tick, after the filter (``wave``), √W


MASTER_FIELDS = MasterTick._fields


class MasterCore:
    """Master side of the teleoperator; see the module docstring for one tick.

    Parameters
    ----------
    scenario : the validated scenario (controller, estimator, plants, ΔT).
    """

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.dt_s = scenario.timing.dt_s
        self.variant = scenario.controller.name
        self.predictive = self.variant in PREDICTIVE
        c = scenario.controller
        self.wave_b_Nspm = c.wave_b_Nspm
        self.port = TdpnPort(self.dt_s)     # the master port's TDPN energies (every controller)
        self.v_rx_sqrtW = 0.0               # newest backward wave (``wave``)
        self.wave_filter = FirstOrderLowPass(c.wave_filter_hz, self.dt_s)
        self.v_used_sqrtW = 0.0             # the backward wave after the filter, as used
        self._E_in_s_base_J = 0.0           # input energy of the slave processes before this one
        self._E_out_s_base_J = 0.0          # output energy of the slave processes before this one
        self._E_out_s_last_J = 0.0          # newest slave-port output energy, all slave processes
        self._slave_unsure = False          # seen gone, not heard from since (``slave_lost``)
        self.eps_v2, self.eps_f2 = c.eps_v2, c.eps_f2
        self.f_pc_max_N, self.v_pc_max_mps = c.f_pc_max_N, c.v_pc_max_mps
        self.plant = MasterPlant(scenario.operator, scenario.master, self.dt_s)
        e = scenario.estimator
        self.kf = RandomWalkKalman(e.theta0, e.P0, e.R1, e.R2)
        self.predictor = ArxPredictor(scenario.predictor.f_max_N)
        self.observer = PassivityObserver(self.dt_s)
        self.alpha_s_filter = FirstOrderLowPass(c.alpha_s_cutoff_hz, self.dt_s)
        cap = next_pow2(scenario.predictor.history_ticks)
        self.f_hist = SlotHistory(cap)      # best-known f_s per slot
        self.v_hist = SlotHistory(cap)      # best-known applied v_sd per slot
        self._E_m_ring = [0.0] * cap        # master-port energy through slot j (no windows needed)
        self._fhat_ring = [0.0] * cap       # f̂_s(j) as booked by the observer
        self._measured = bytearray(cap)     # 1 where f_hist holds a measurement
        self._mask = cap - 1
        self.max_horizon = cap - 4
        self.newest_n = -1                  # newest measured slot; slots < 0 are rest
        self.f_md_N = 0.0
        self.E_m_J = 0.0
        self.W_true_J = 0.0
        self.W_true_n = -1
        self.n_stale = 0                    # backward packets older than the newest
        self.n_truncated = 0                # ticks whose horizon exceeded the history
        self.n_skipped = 0                  # missed deadlines (see ``skip``)
        self.n_too_old = 0                  # backward packets older than the history
        self.n_rebooked = 0                 # slots the slave applied differently than booked
        self.n_from_future = 0              # backward packets for slots beyond the current tick
        self.n_safe = 0                     # ticks in the safe state (a peer gone)
        self.n_slave_restarts = 0           # new slave processes taken over (``slave_restarted``)
        self._E_s_base_J = 0.0              # slave-port energy of the slave processes before this one
        self._E_s_last_J = 0.0              # newest slave-port energy, all slave processes
        self._tick = 0
        self._last = (0.0, 0.0, 0.0)        # f̂_s, f_m, v_sd of the last full step

    # -- backward packets -------------------------------------------------------------
    def ingest(self, pkt: BackwardPacket) -> None:
        """Fold one backward packet into the history, estimator, observer and W_true."""
        j = pkt.n
        if j <= self.newest_n:
            self.n_stale += 1
            return
        if self._tick - j > self.max_horizon:       # older than the history: cannot be placed
            self.n_too_old += 1
            return
        if j > self._tick:                          # a slot the master has not produced yet
            self.n_from_future += 1
            return
        f_s = pkt.f_s_N
        self.f_hist[j] = f_s
        booked = self.v_hist[j - 1]
        self.port.receive(self._E_in_s_base_J + pkt.E_in_J)
        self._E_out_s_last_J = self._E_out_s_base_J + pkt.E_s_J + pkt.E_in_J   # E_s = E_out − E_in
        self.v_rx_sqrtW = pkt.prev_v_sqrtW
        # tdpn and wave have no observer to rebook and no estimator to feed
        if self.predictive and j >= 1 and pkt.prev_v_sd_mps != booked:   # the slave held another command
            self.observer.rebook(self._fhat_ring[(j - 1) & self._mask], booked, pkt.prev_v_sd_mps)
            self.n_rebooked += 1
        self.v_hist[j - 1] = pkt.prev_v_sd_mps
        if self.predictive:
            mask, meas = self._mask, self._measured
            meas[j & mask] = 1
            if ((j < 1 or meas[(j - 1) & mask]) and (j < 2 or meas[(j - 2) & mask])
                    and (j < 3 or meas[(j - 3) & mask])):
                fb, vb = self.f_hist.buf, self.v_hist.buf
                i1, i2, i3 = (j - 1) & mask, (j - 2) & mask, (j - 3) & mask
                psi = (-fb[i1], -fb[i2], -fb[i3], vb[i1], vb[i2], vb[i3])   # ψ(j), eq. (9)
                self.kf.update(psi, f_s)
        E_s = self._E_s_base_J + pkt.E_s_J
        self._E_s_last_J = E_s
        self.newest_n = j
        self.f_md_N = f_s
        self.W_true_J = (self._E_m_ring[(j - 1) & self._mask] if j >= 1 else 0.0) - E_s
        self.W_true_n = j - 1

    def _book(self, n: int, f_hat: float, v_sd: float, dE_m_J: float) -> None:
        """Slot n's expectations (until the slave reports) and the master-port energy."""
        i, cap = n & self._mask, self._mask + 1
        if n > self.newest_n:
            fb = self.f_hist.buf
            fb[i] = fb[i + cap] = f_hat
            self._measured[i] = 0
        vb = self.v_hist.buf
        vb[i] = vb[i + cap] = v_sd
        self._fhat_ring[i] = f_hat
        self.E_m_J += dE_m_J
        self._E_m_ring[i] = self.E_m_J

    # -- one tick -----------------------------------------------------------------------
    def _take(self, inbox: Sequence[BackwardPacket], restart_at: int | None) -> None:
        """Fold the inbox in slot order; from ``restart_at`` on it is a new slave process's."""
        if restart_at is not None:
            for pkt in sorted(inbox[:restart_at]):
                self.ingest(pkt)
            self.slave_restarted()
            inbox = inbox[restart_at:]
        if inbox:
            for pkt in (sorted(inbox) if len(inbox) > 1 else inbox):
                self.ingest(pkt)

    def step(self, n: int, inbox: Sequence[BackwardPacket] = (), *,
             restart_at: int | None = None) -> tuple[ForwardPacket, MasterTick]:
        """Run master tick ``n`` with the backward packets that arrived since the last.

        ``restart_at``: the inbox's packets from that index on come from a new
        slave process (:meth:`slave_restarted` is called between the two parts).
        """
        dt = self.dt_s
        plant = self.plant
        t_s = n * dt
        x_m, v_m, v_cmd, x_cmd, f_h = plant.sample(t_s)

        self._tick = n
        self._take(inbox, restart_at)
        f_md = self.f_md_N
        theta = self.kf.theta
        j0 = self.newest_n
        u = 0.0
        if self.predictive:
            # k-step prediction from the newest measured slot (Section III-B)
            if n - j0 > self.max_horizon:
                j0 = n - self.max_horizon
                self.n_truncated += 1
            f_raw = self.predictor.predict_raw(theta, self.f_hist, self.v_hist, j0, n)
            f_hat = self.predictor.saturate(f_raw)

            # observer, eq. (20) with into-network powers (docs/design.md §1.1)
            P_m = f_md * v_m                           # (25)
            P_s = -f_hat * v_m                         # (26), into the network, before correction
            Wp = self.observer.W_plus_J
            W = self.observer.observe(P_m, P_s)

            # Table I, guards, α_s filter, caps
            row = table1(self.variant, W, Wp, P_m, P_s, dt)
            v_m2, f2 = v_m * v_m, f_hat * f_hat
            a_m, a_s_req, guarded = alphas(row, v_m2, f2, dt, self.eps_v2, self.eps_f2)
            a_s = self.alpha_s_filter.step(a_s_req)
            f_pc = _clamp(a_m * v_m, self.f_pc_max_N)          # (23)
            v_pc = _clamp(a_s * f_hat, self.v_pc_max_mps)      # (24)
            if f_pc != a_m * v_m:
                a_m = f_pc / v_m
            if v_pc != a_s * f_hat:
                a_s = v_pc / f_hat
            W_plus = self.observer.correct(W, f_pc * v_m + v_pc * f_hat)
            W_table, case, clipped = W + row.E_m_J + row.E_s_J, row.case, row.clipped
        elif self.variant == "tdpn":
            # the master port of the TDPN: impedance correction against E_in,s received
            f_hat = f_raw = P_s = a_s_req = a_s = v_pc = 0.0
            P_m = f_md * v_m
            W = self.port.observe(P_m)
            a_m, case, clipped, guarded = 0.0, 0, False, False
            if W < 0.0 and P_m < 0.0:          # only an output is corrected, and never beyond it
                if v_m * v_m >= self.eps_v2:
                    a_m, case = min(-W, -dt * P_m) / (dt * v_m * v_m), 1
                else:
                    guarded = True
            f_pc = _clamp(a_m * v_m, self.f_pc_max_N)
            if f_pc != a_m * v_m:
                a_m = f_pc / v_m
            W_plus = W_table = 0.0             # the port's, once booked below
        else:
            # wave variables: the displayed force and the forward wave from v_m and v
            f_hat = f_raw = P_s = a_s_req = a_s = v_pc = f_pc = a_m = 0.0
            case, clipped, guarded = 0, False, False
            self.v_used_sqrtW = self.wave_filter.step(self.v_rx_sqrtW)
            f_md, u = wave.master(self.wave_b_Nspm, v_m, self.v_used_sqrtW)
            P_m = f_md * v_m
            W = W_plus = W_table = 0.0

        f_m = f_md + f_pc
        v_sd = v_m - v_pc
        self._book(n, f_hat, v_sd, dt * f_m * v_m)
        W_port = self.port.book(f_m * v_m, dt * f_pc * v_m)
        if self.variant == "tdpn":
            W_plus = W_table = W_port
        E_m_cont = plant.E_m_cont_J

        plant.advance(f_m)
        record = MasterTick(
            n, t_s, v_cmd, x_m, v_m, f_h, f_md, f_hat, f_raw, n - j0, P_m, P_s,
            W, W_plus, W_table, case, clipped, guarded,
            a_m, a_s_req, a_s, f_pc, v_pc, v_sd, f_m, E_m_cont, self.E_m_J,
            self.W_true_J, self.W_true_n, *theta, False, False, *self._energies(u))
        self._last = (f_hat, f_m, v_sd)
        return ForwardPacket(n, v_m, v_pc, self._budget_J(), u), record

    def _budget_J(self) -> float:
        """The master's input energy as the current slave's budget (minus what earlier slaves took)."""
        taken = self._E_out_s_last_J if self._slave_unsure else self._E_out_s_base_J
        return max(self.port.E_in_J - taken, 0.0)

    def _energies(self, u: float) -> tuple[float, ...]:
        p = self.port
        return p.E_in_J, p.E_out_J, p.E_diss_J, p.E_in_remote_J, u, self.v_used_sqrtW

    def safe(self, n: int, inbox: Sequence[BackwardPacket] = (), *, restart_at: int | None = None) -> MasterTick:
        """Tick ``n`` while the slave or the relay is gone: the safe state of docs/design.md §2.2.

        The device displays no network force (``f_m = 0``: the operator moves
        the bare device), no packet goes out, and the slave is stopped or
        unreachable, so slot n is booked with ``v_sd = 0``: the observer sees
        ``P_m = P_s = 0`` and ``W⁺`` stays where it was — no energy is counted
        that did not flow.  Backward packets that still arrive are measurements
        and are folded in as usual.  A slave that held another command there
        reports it, and the slot is rebooked (``ingest``).
        """
        dt = self.dt_s
        plant = self.plant
        t_s = n * dt
        x_m, v_m, v_cmd, x_cmd, f_h = plant.sample(t_s)
        self._tick = n
        self._take(inbox, restart_at)
        if self.variant == "wave":          # nothing flows: the held wave and its filter start afresh
            self.v_rx_sqrtW = self.v_used_sqrtW = self.wave_filter.y = 0.0
        W = (self.observer.observe(0.0, 0.0) if self.predictive
             else self.port.observe(0.0) if self.variant == "tdpn" else 0.0)
        self.observer.correct(W, 0.0)
        self._book(n, 0.0, 0.0, 0.0)
        self.port.book(0.0, 0.0)
        E_m_cont = plant.E_m_cont_J
        plant.advance(0.0)
        self.n_safe += 1
        self._last = (0.0, 0.0, 0.0)
        return MasterTick(
            n, t_s, v_cmd, x_m, v_m, f_h, 0.0, 0.0, 0.0, n - self.newest_n, 0.0, 0.0,
            W, W, W, 0, False, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, E_m_cont,
            self.E_m_J, self.W_true_J, self.W_true_n, *self.kf.theta, False, True, *self._energies(0.0))

    def slave_restarted(self) -> None:
        """A new slave process took over: its port energy ``E_s`` counts from 0 again.

        Its reports are added to the slave-port energy of the processes before
        it, so ``W_true`` stays one account of the whole run.  What the killed
        process did after its last report died with it (it is in no packet);
        the safe state it left in makes that a few ticks at most.  For the TDPN
        the same holds of its energies: the new slave's input energy adds to
        the old ones', and its budget is the master's input energy less what
        the old slaves took out.
        """
        self._E_s_base_J = self._E_s_last_J
        self._E_in_s_base_J = self.port.E_in_remote_J
        self._E_out_s_base_J = self._E_out_s_last_J
        self._slave_unsure = False
        self.n_slave_restarts += 1

    def slave_lost(self) -> None:
        """The slave was seen gone: it may come back as a new process (``slave_restarted``).

        Until it is heard from again, the budget sent is the one a new process
        needs — the master's input energy less everything the slaves reported
        taking out, reports still in flight included as they arrive — because
        its first packets leave before its first report comes back.  The same
        process back (``slave_back``) is not hurt: it keeps the largest budget
        it has seen.
        """
        self._slave_unsure = True

    def slave_back(self) -> None:
        """The slave seen gone is back as the same process: its budget is its own again."""
        self._slave_unsure = False

    def skip(self, n: int) -> MasterTick:
        """Tick ``n`` whose deadline the process missed: no packet goes out.

        The device keeps its last force command over the tick and the slave will
        hold its last velocity command for slot n, so the observer books exactly
        that — ``ΔT·(f_m·v_m − f̂_s·v_sd)`` with the held values and no
        correction — and nothing is charged for a dissipation that never happened.
        """
        dt = self.dt_s
        plant = self.plant
        t_s = n * dt
        x_m, v_m, v_cmd, x_cmd, f_h = plant.sample(t_s)
        f_hat, f_m, v_sd = self._last
        P_m, P_s = f_m * v_m, -f_hat * v_sd
        if self.predictive:
            W = self.observer.observe(P_m, P_s)
            self.observer.correct(W, 0.0)
        elif self.variant == "tdpn":
            W = self.port.observe(P_m)
        else:
            W = 0.0
        self._tick = n
        self._book(n, f_hat, v_sd, dt * f_m * v_m)
        W_port = self.port.book(P_m, 0.0)
        W_plus = W_port if self.variant == "tdpn" else W
        E_m_cont = plant.E_m_cont_J
        plant.advance(f_m)
        self.n_skipped += 1
        # the held command is logged whole as displayed force, so the record keeps
        # f_m = f_md + f_PC and P_m = f_md·v_m with f_PC = 0
        return MasterTick(
            n, t_s, v_cmd, x_m, v_m, f_h, f_m, f_hat, f_hat, n - self.newest_n, P_m, P_s,
            W, W_plus, W_plus, 0, False, False, 0.0, 0.0, 0.0, 0.0, 0.0, v_sd, f_m, E_m_cont,
            self.E_m_J, self.W_true_J, self.W_true_n, *self.kf.theta, True, False, *self._energies(0.0))


def _clamp(x: float, lim: float) -> float:
    return lim if x > lim else -lim if x < -lim else x
