"""The master core: operator + master device, the slot accounting, and a controller.

One call of :meth:`MasterCore.step` is one master tick n (docs/design.md §1.2, §2.1):

1. sample the device, ``v_m(n)``;
2. fold in the backward packets that arrived: the displayed force
   ``f_md(n)`` is the newest measured ``f_s``, the confirmed network energy
   ``W_true`` follows each new slot, and the controller sees each new slot's
   report (the predictive TDPC updates its estimator with it, eq. 18);
3. the controller's correction of tick n (:mod:`tdpc_net.controllers.interface`; the
   predictive TDPC of :mod:`tdpc_net.controllers.ptdpc` predicts ``f̂_s(n)``, observes
   ``W(n)`` with eq. 20 and applies Table I);
4. display ``f_m = f_md + f_PC`` (eq. 23) and send packet n with ``v_PC(n)``
   (eq. 24);
5. book the master-port energy and the port's TDPN ledger, and advance the
   device to tick n+1.

:meth:`MasterCore.safe` is the tick while a peer is gone (docs/design.md §2.2): no
network force on the device, no packet, nothing booked that did not
flow.  :meth:`MasterCore.skip` is a missed deadline.  :meth:`MasterCore.slave_restarted`
rebases the slave's port energy when a new slave process takes over.  Every
controller books the master port's TDPN energies and sends its input energy,
so that any run can be read with the TDPN's eyes.

No clock and no network: the caller gives ``n`` and the inbox.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Sequence

from .controllers.interface import MasterControl, MasterCorrection
from .history import next_pow2
from .records import builder
from .device import ExternalDevice
from .master_plant import HeldCommandMasterPlant, MasterPlant, master_plant
from .messages import BackwardPacket, ForwardPacket
from .port_energy import TdpnPort
from .scenario import Scenario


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
#: a MasterTick set by name; ``reset()`` gives the correction's fields their defaults
MasterTickBuilder = builder(MasterTick, defaults=MasterCorrection._field_defaults)


class MasterCore:
    """Master side of the teleoperator; see the module docstring for one tick.

    Parameters
    ----------
    scenario : the validated scenario (controller, estimator, plants, ΔT).
    control : the master side of the scenario's controller
        (:func:`tdpc_net.controllers.registry.master`).
    plant : the operator and device; default the scenario's model
        (:func:`tdpc_net.master_plant.master_plant`), an
        :class:`~tdpc_net.device.ExternalDevice` for a device process.
    """

    def __init__(self, scenario: Scenario, *, control: MasterControl,
                 plant: MasterPlant | HeldCommandMasterPlant | ExternalDevice | None = None):
        self.scenario = scenario
        self.dt_s = scenario.timing.dt_s
        self.control = control
        self.port = TdpnPort(self.dt_s, exact=scenario.exact_port_energy)   # the master port's TDPN energies
        self._held = (0.0, 0.0)             # (f_m, x_m) of the last tick: its exact energy, a tick late
        self._E_in_s_base_J = 0.0           # input energy of the slave processes before this one
        self._E_out_s_base_J = 0.0          # output energy of the slave processes before this one
        self._slave_unsure = False          # seen gone, not heard from since (``slave_lost``)
        self.plant = plant or master_plant(scenario.operator, scenario.master, self.dt_s, scenario.excitation)
        cap = next_pow2(scenario.predictor.history_ticks)
        self._E_m_ring = [0.0] * cap        # master-port energy through slot j (no windows needed)
        self._mask = cap - 1
        self.max_horizon = cap - 4
        self.newest_n = -1                  # newest measured slot; slots < 0 are rest
        self.f_md_N = 0.0
        self.x_s_m = 0.0                    # the newest measured slave position (for a display only)
        self.E_m_J = 0.0
        self.W_true_J = 0.0
        self.W_true_n = -1
        self.n_stale = 0                    # backward packets older than the newest
        self.n_skipped = 0                  # missed deadlines (see ``skip``)
        self.n_too_old = 0                  # backward packets older than the history
        self.n_from_future = 0              # backward packets for slots beyond the current tick
        self.n_safe = 0                     # ticks in the safe state (a peer gone)
        self.n_slave_restarts = 0           # new slave processes taken over (``slave_restarted``)
        self._E_s_base_J = 0.0              # slave-port energy of the slave processes before this one
        self._E_s_last_J = 0.0              # newest slave-port energy, all slave processes
        self._tick = 0
        self._last = (0.0, 0.0, 0.0)        # f̂_s, f_m, v_sd of the last full step
        self._rec = MasterTickBuilder()     # the tick's record, set by name

    @property
    def n_truncated(self) -> int:
        """Ticks whose prediction horizon exceeded the history (the controller counts them)."""
        return self.control.n_truncated

    @property
    def n_rebooked(self) -> int:
        """Slots the slave applied differently than booked (the controller counts them)."""
        return self.control.n_rebooked

    # -- backward packets -------------------------------------------------------------
    def ingest(self, pkt: BackwardPacket) -> None:
        """Fold one backward packet into the accounting, the controller and W_true."""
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
        self.port.receive(self._E_in_s_base_J + pkt.E_in_J, self._E_out_s_base_J + pkt.E_out_J)
        E_s = self._E_s_base_J + pkt.E_s_J
        self.control.receive(j, pkt, E_s)
        self._E_s_last_J = E_s
        self.newest_n = j
        self.f_md_N = pkt.f_s_N
        self.x_s_m = pkt.x_s_m
        self.W_true_J = (self._E_m_ring[(j - 1) & self._mask] if j >= 1 else 0.0) - E_s
        self.W_true_n = j - 1

    def _book(self, n: int, f_hat: float, v_sd: float, dE_m_J: float) -> None:
        """Slot n as commanded (for the controller) and the master-port energy through it."""
        self.control.book(n, f_hat, v_sd, self.newest_n)
        self.E_m_J += dE_m_J
        self._E_m_ring[n & self._mask] = self.E_m_J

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
        self._settle(x_m)
        self._tick = n
        self._take(inbox, restart_at)
        r = self._rec
        r.reset()
        r.f_md_N, r.horizon = self.f_md_N, n - self.newest_n
        self.control.step(n, v_m, self.newest_n, self.port, r)
        f_pc = r.f_pc_N
        f_m = r.f_md_N + f_pc
        v_sd = v_m - r.v_pc_mps
        self._book(n, r.f_hat_N, v_sd, dt * f_m * v_m)
        W_port = self.port.book(f_m * v_m, dt * f_pc * v_m)
        if self.control.observer_is_port:
            r.W_plus_J = r.W_table_J = W_port
        r.E_m_cont_J = plant.E_m_cont_J
        plant.advance(f_m)
        self._last, self._held = (r.f_hat_N, f_m, v_sd), (f_m, x_m)
        self._fill(r, n, t_s, v_cmd, x_m, v_m, f_h, v_sd, f_m, skipped=False, safe=False)
        return ForwardPacket(n, v_m, r.v_pc_mps, self._budget_J(), r.u_sqrtW), r.freeze()

    def _settle(self, x_m: float) -> None:
        """An exact ledger books the last tick's held force over the travel since: f_m·Δx_m, as the
        plant knows it (a device process: the forces it reports it displayed, docs/devices.md)."""
        if self.port.exact:
            f_m, x_prev = self._held
            self.port.settle(self.plant.held_work_J(f_m, x_prev, x_m))

    def _fill(self, r: Any, n: int, t_s: float, v_cmd: float, x_m: float, v_m: float,
              f_h: float, v_sd: float, f_m: float, *, skipped: bool, safe: bool) -> None:
        """The record's fields that are the core's (the controller wrote the correction's)."""
        p = self.port
        r.n, r.t_s, r.v_cmd_mps, r.x_m_m, r.v_m_mps, r.f_h_N = n, t_s, v_cmd, x_m, v_m, f_h
        r.v_sd_mps, r.f_m_N, r.E_m_J, r.W_true_J, r.W_true_n = v_sd, f_m, self.E_m_J, self.W_true_J, self.W_true_n
        r.th_b1, r.th_b2, r.th_b3, r.th_g1, r.th_g2, r.th_g3 = self.control.theta
        r.skipped, r.safe = skipped, safe
        r.E_in_m_J, r.E_out_m_J, r.E_diss_m_J, r.E_in_s_rx_J = p.E_in_J, p.E_out_J, p.E_diss_J, p.E_in_remote_J

    def _budget_J(self) -> float:
        """The master's input energy as the current slave's budget (minus what earlier slaves took)."""
        taken = self.port.E_out_remote_J if self._slave_unsure else self._E_out_s_base_J
        return max(self.port.E_in_J - taken, 0.0)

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
        self._settle(x_m)
        self._tick = n
        self._take(inbox, restart_at)
        W = self.control.safe(n, self.newest_n, self.port)
        self._book(n, 0.0, 0.0, 0.0)
        self.port.book(0.0, 0.0)
        r = self._rec
        r.reset()
        r.f_md_N, r.W_J, r.W_plus_J, r.W_table_J, r.horizon = 0.0, W, W, W, n - self.newest_n
        r.v_sqrtW, r.E_m_cont_J = self.control.v_used_sqrtW, plant.E_m_cont_J
        plant.advance(0.0)
        self.n_safe += 1
        self._last, self._held = (0.0, 0.0, 0.0), (0.0, x_m)
        self._fill(r, n, t_s, v_cmd, x_m, v_m, f_h, 0.0, 0.0, skipped=False, safe=True)
        return r.freeze()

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
        self._E_out_s_base_J = self.port.E_out_remote_J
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
        self._settle(x_m)
        f_hat, f_m, v_sd = self._last
        P_m, P_s = f_m * v_m, -f_hat * v_sd
        W = self.control.skip(n, P_m, P_s, self.port)
        self._tick = n
        self._book(n, f_hat, v_sd, dt * f_m * v_m)
        W_port = self.port.book(P_m, 0.0)
        W_plus = W_port if self.control.observer_is_port else W
        r = self._rec
        r.reset()
        # the held command is logged whole as displayed force, so the record keeps
        # f_m = f_md + f_PC and P_m = f_md·v_m with f_PC = 0
        r.f_md_N, r.f_hat_N, r.f_hat_raw_N, r.horizon = f_m, f_hat, f_hat, n - self.newest_n
        r.P_m_W, r.P_s_W, r.W_J, r.W_plus_J, r.W_table_J = P_m, P_s, W, W_plus, W_plus
        r.v_sqrtW, r.E_m_cont_J = self.control.v_used_sqrtW, plant.E_m_cont_J
        plant.advance(f_m)
        self._held = (f_m, x_m)
        self.n_skipped += 1
        self._fill(r, n, t_s, v_cmd, x_m, v_m, f_h, v_sd, f_m, skipped=True, safe=False)
        return r.freeze()
