"""The slave core: slave arm + velocity loop + environment, with a playout buffer.

Each slave tick m serves *slot* n = m − D (docs/design.md §1.2): it applies packet n,
which the master sent D ticks earlier, so that under delay jitter smaller than
the buffer the alignment stays exact.  A tick is two calls, so that even a
zero-delay loop is causal:

* :meth:`SlaveCore.measure` samples ``f_s`` and ``v_s`` at the start of slot n
  (before packet n is applied) and returns the backward packet for slot n;
* :meth:`SlaveCore.actuate` takes the forward packets that arrived, applies
  packet n (or holds the previous command if it is missing: a missed slot),
  and advances the plant one tick.  With ``safe=True`` (a peer is gone,
  docs/design.md §2.2) it applies ``v_sd = 0`` instead: the velocity loop brings the
  arm to rest, and the port does no work.

The controller decides the command applied from the packet
(:mod:`tdpc_net.controllers.interface`): the Table I family applies ``v_sd = v_m − v_PC`` as
computed at the master; ``tdpn`` corrects with the slave's own admittance
``v_PC = α_s·f_s`` from the *measured* f_s against the master's input energy
carried by the packet it applies (:mod:`tdpc_net.controllers.tdpn`); ``wave`` commands
``v_sd = (√(2b)·u − f_s)/b`` from the packet's wave u and returns the backward
wave of the slot in the next slot's packet (:mod:`tdpc_net.controllers.wave`).

A missed slot holds the previous packet (its v_m, v_PC, E_in or u).  Every
controller books the slave port's TDPN energies.

The slave reads its sensors once per tick, at the tick's start
(:mod:`tdpc_net.sensor`): the measured f_s and the encoder's velocity are what
the backward packet carries and what the controller and the port's ledgers
use; the plant's true force and state are recorded beside them
(``f_s_true_N``, docs/design.md §3.15).  The environment's stiffness follows
``environment.K_steps`` by tick.

No clock and no network: the caller gives ``m`` and the inbox.
"""


from __future__ import annotations

from typing import Any, Iterable, NamedTuple

from .controllers.interface import SlaveCommand, SlaveControl
from .messages import BackwardPacket, ForwardPacket
from .port_energy import TdpnPort
from .records import builder
from .scenario import Scenario
from .sensor import Sensor
from .slave_plant import slave_plant


class SlaveTick(NamedTuple):
    """Everything worth logging about one slave tick (SI units in the names)."""

    m: int                 #: slave tick
    n: int                 #: slot served, m − D
    applied_n: int         #: packet whose command was applied (−1: none yet)
    missed: bool           #: packet n was not there in time; previous command held
    v_m_mps: float         #: v_m of the applied packet
    v_pc_mps: float        #: v_PC of the applied packet
    v_sd_mps: float        #: command applied over the tick
    f_s_N: float           #: the *measured* environment force at the start of the slot (what the controllers use)
    v_s_mps: float         #: the arm's true velocity
    x_s_m: float           #: the arm's true position
    E_s_cont_J: float      #: ∫ f_s v_sd dt up to the start of the slot
    E_s_J: float           #: ΔT·Σ_{i≤n} f_s(i)·v_sd(i), packet-indexed slave-port energy
    safe: bool             #: a peer is gone: v_sd = 0 whatever arrived
    v_pc_slave_mps: float  #: the slave's own correction (``tdpn``), v_sd = v_m − v_PC,slave
    alpha_slave: float     #: its α_s [m/(N·s)]
    W_slave_J: float       #: the slave's TDPN observer W⁺ after the correction
    E_in_s_J: float        #: slave-port input energy ΔT·Σ max(−f_s v_sd, 0), this slot included
    E_out_s_J: float       #: slave-port output energy ΔT·Σ max(f_s v_sd, 0), this slot included
    E_diss_s_J: float      #: energy dissipated by the slave's correction
    E_in_m_rx_J: float     #: the master's input energy of the applied packet (the slave's budget)
    u_sqrtW: float         #: forward wave applied, after the filter (``wave``), √W
    v_sqrtW: float         #: backward wave of this slot (``wave``), √W
    f_s_true_N: float      #: the environment's true force at the start of the slot (the physics)
    v_s_meas_mps: float    #: the velocity the slave reports (the encoder's, by differencing)
    x_s_meas_m: float      #: the encoder's position
    contact: bool          #: the arm is in contact with the environment
    K_env_Npm: float       #: the environment's stiffness over the tick (``environment.K_steps``)


SLAVE_FIELDS = SlaveTick._fields
#: a SlaveTick set by name (every field is set every tick)
SlaveTickBuilder = builder(SlaveTick, defaults={})


class SlaveCore:
    """Slave side of the teleoperator; see the module docstring for one tick.

    Parameters
    ----------
    scenario : the validated scenario (plants, ΔT, playout D).
    playout_ticks : D, overriding the scenario's (e.g. chosen from a delay profile).
    control : the slave side of the scenario's controller
        (:func:`tdpc_net.controllers.registry.slave`).
    plant : the arm and what it touches; default the scenario's
        (:func:`tdpc_net.slave_plant.slave_plant`), an :class:`~tdpc_net.robot.ExternalRobot`
        for a robot process.
    """

    def __init__(self, scenario: Scenario, playout_ticks: int | None = None, *, control: SlaveControl,
                 plant: Any = None):
        self.dt_s = scenario.timing.dt_s
        self.playout_ticks = scenario.playout_ticks if playout_ticks is None else playout_ticks
        # the arm: the scenario's plant, or a robot process's (an ExternalRobot, docs/devices.md)
        self.plant = plant or slave_plant(scenario.slave, scenario.environment, self.dt_s)
        #: a robot process's plant is read when its readings came, at the next tick's start
        self._reads_at_start = getattr(self.plant, "reads_at_tick_start", False)
        self.stiffness = scenario.stiffness
        self.plant.set_K(self.stiffness.at(0))
        self._f_true_N = 0.0             # the plant's force at the start of the coming tick
        self.sensor = Sensor.from_config(scenario.sensor, self.dt_s)
        self._meas = self._sense()        # what the slave measures at the start of the coming tick
        self.control = control
        self.port = TdpnPort(self.dt_s, exact=scenario.exact_port_energy)   # the slave port's TDPN energies
        #: the TDPN guard also at the plant's own steps (docs/design.md §3.16)
        self._guard_steps = (scenario.controller.plant_rate_guard and control.guards_output
                             and getattr(self.plant, "guards_steps", False))
        self._held = (0.0, 0.0)           # (f_s, v_sd) of the last tick: its exact energy, a tick late
        self._buffer: dict[int, ForwardPacket] = {}
        self.applied_n = -1
        self.v_m_mps = 0.0
        self.v_pc_mps = 0.0
        self.v_sd_mps = 0.0
        self.E_s_J = 0.0
        self.n_late = 0          # packets that arrived after their slot had passed
        self.n_duplicate = 0     # packets for a slot already buffered
        self.n_missed = 0        # slots n ≥ 0 served without their packet
        self.n_from_future = 0   # packets for a slot the master has not reached
        self.n_safe = 0          # ticks in the safe state
        self._rec = SlaveTickBuilder()

    @property
    def n_guarded(self) -> int:
        """Slots on which a guard vetoed the slave's own correction (the controller counts them)."""
        return self.control.n_guarded

    def measure(self, m: int) -> BackwardPacket | None:
        """Sample slot ``m − D``; ``None`` before slot 0 (the arm is at rest)."""
        if self._reads_at_start:          # a robot's readings came for this tick: read them now
            self._meas = self._sense()
        n = m - self.playout_ticks
        if n < 0:
            return None
        f_s, x_s, v_s = self._meas
        return BackwardPacket(n, f_s, v_s, self.applied_n, self.v_sd_mps,
                              self.E_s_J, self.plant.E_s_cont_J, self.port.E_in_J, self.control.wave_out_sqrtW,
                              self.port.E_out_J, x_s)

    def _sense(self) -> tuple[float, float, float]:
        """The sensors read the plant at the start of a tick, once (:mod:`tdpc_net.sensor`)."""
        p = self.plant
        f = self._f_true_N = p.f_s_N
        return self.sensor.measure(f, p.x_s, p.v_s)

    def actuate(self, m: int, inbox: Iterable[ForwardPacket] = (), *, safe: bool = False) -> SlaveTick:
        """Apply slot ``m − D`` with the packets that arrived, and advance one tick.

        ``safe``: a peer is gone; packet n is consumed but not applied, ``v_sd = 0``.
        """
        n = m - self.playout_ticks
        buf = self._buffer
        for arrived in inbox:
            if arrived.n < n:
                self.n_late += 1
            elif arrived.n > m:             # the master cannot have sent it yet
                self.n_from_future += 1
            elif arrived.n in buf:
                self.n_duplicate += 1
            else:
                buf[arrived.n] = arrived
        pkt = buf.pop(n, None)
        missed = False
        port = self.port
        if pkt is not None and not safe:
            self.applied_n, self.v_m_mps, self.v_pc_mps = pkt.n, pkt.v_m_mps, pkt.v_pc_mps
            self.control.apply(pkt)
            port.receive(pkt.E_in_J)
        elif pkt is None and n >= 0 and not safe:
            missed = True
            self.n_missed += 1
        p = self.plant
        f_s, x_meas, v_meas = self._meas
        v_s, x_s, E_s_cont = p.v_s, p.x_s, p.E_s_cont_J
        f_true, contact, K = self._f_true_N, p.in_contact, p.K
        if port.exact:                    # the last tick's held command against the force's integral
            f_prev, v_prev = self._held
            port.settle(-p.held_work_J(v_prev, self.sensor.impulse_Ns(p.impulse_Ns, f_prev, f_s)))
        if safe:                          # nothing flows
            self.v_m_mps = self.v_pc_mps = 0.0
            self.control.safe()
            self.n_safe += 1
            cmd = SlaveCommand(v_sd_mps=0.0)
        else:
            cmd = self.control.command(f_s, self.v_m_mps, self.v_pc_mps, port)
        v_sd = self.v_sd_mps = cmd.v_sd_mps
        W_slave = port.book(-f_s * v_sd, self.dt_s * cmd.v_pc_slave_mps * f_s)
        self.E_s_J += self.dt_s * f_s * v_sd
        self._held = (f_s, v_sd)
        if self._guard_steps:             # no step's output beyond the master's input energy received
            p.advance(v_sd, allowance_J=port.E_in_remote_J)
        else:
            p.advance(v_sd)
        if not self.stiffness.constant:
            p.set_K(self.stiffness.at(m + 1))
        if not self._reads_at_start:
            self._meas = self._sense()
        r = self._rec
        r.m, r.n, r.applied_n, r.missed, r.v_m_mps, r.v_pc_mps = m, n, self.applied_n, missed, self.v_m_mps, self.v_pc_mps
        r.v_sd_mps, r.f_s_N, r.v_s_mps, r.x_s_m, r.E_s_cont_J, r.E_s_J = v_sd, f_s, v_s, x_s, E_s_cont, self.E_s_J
        r.safe, r.v_pc_slave_mps, r.alpha_slave, r.W_slave_J = safe, cmd.v_pc_slave_mps, cmd.alpha_slave, W_slave
        r.E_in_s_J, r.E_out_s_J, r.E_diss_s_J, r.E_in_m_rx_J = port.E_in_J, port.E_out_J, port.E_diss_J, port.E_in_remote_J
        r.u_sqrtW, r.v_sqrtW = cmd.u_sqrtW, self.control.wave_out_sqrtW
        r.f_s_true_N, r.v_s_meas_mps, r.x_s_meas_m, r.contact, r.K_env_Npm = f_true, v_meas, x_meas, contact, K
        return r.freeze()
