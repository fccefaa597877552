"""The controller interface: one object per side behind it (docs/design.md §3.12).

A controller is a pair of classes, a :class:`MasterControl` and a
:class:`SlaveControl`, registered under its name in :mod:`tdpc_net.controllers.registry`.
The cores (:class:`tdpc_net.master.MasterCore`, :class:`tdpc_net.slave.SlaveCore`,
each handed its side by whoever builds it)
own what every controller shares — the plants, the index alignment, the playout
buffer, the packet-indexed energies, the TDPN energy ledger of each port
(:class:`tdpc_net.port_energy.TdpnPort`), restarts and the safe state — and ask the
controller only for what differs:

master, once per tick
    :meth:`MasterControl.receive` each new slot's backward packet (after the
    core has placed it); :meth:`MasterControl.step` the correction of tick n,
    written by name into the tick's record (the fields of :class:`MasterCorrection`);
    :meth:`MasterControl.book` what tick n commanded; or instead
    :meth:`MasterControl.safe` (a peer gone) or :meth:`MasterControl.skip` (a missed deadline).
slave, once per tick
    :meth:`SlaveControl.apply` the packet of the slot; :meth:`SlaveControl.command`
    the velocity command from it and the measured force, a :class:`SlaveCommand`;
    or instead :meth:`SlaveControl.safe`.

Every method gets what it needs as arguments; a controller keeps only its own
state, and a core holds no state of a controller that is not running.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

from ..messages import BackwardPacket, ForwardPacket

if TYPE_CHECKING:
    from ..port_energy import TdpnPort


class MasterCorrection(NamedTuple):
    """What a master controller decides at tick n: the fields of the tick's record it writes.

    The declaration, with the value each field has when a controller does not
    write it; :meth:`MasterControl.step` sets them by name on the tick's record
    builder (:mod:`tdpc_net.records`), which the core resets to these defaults
    first, and gives ``f_md_N`` (the newest measured force) and ``horizon``
    (n − the newest measured slot).
    """

    f_md_N: float              #: network force to display before the correction
    f_pc_N: float = 0.0        #: impedance correction f_PC = α_m·v_m, as applied (eq. 23)
    v_pc_mps: float = 0.0      #: admittance correction sent to the slave, v_sd = v_m − v_PC (eq. 24)
    P_m_W: float = 0.0         #: master-port power into the network, before the correction
    P_s_W: float = 0.0         #: slave-port power the observer books (predicted)
    W_J: float = 0.0           #: observed energy W(n) before the correction
    W_plus_J: float = 0.0      #: W⁺(n) after it
    W_table_J: float = 0.0     #: what the rule alone would leave (no guard, filter or cap)
    case: int = 0              #: the rule that acted (Table I row 1..6; 0 none; −1 W < 0 and no row)
    clipped: bool = False      #: the rule asked for α < 0
    guarded: bool = False      #: a denominator guard vetoed an action
    alpha_m: float = 0.0       #: applied α_m [N·s/m]
    alpha_s_req: float = 0.0   #: α_s the rule asked for, before any filter
    alpha_s: float = 0.0       #: applied α_s [m/(N·s)]
    f_hat_N: float = 0.0       #: predicted slave force f̂_s(n), saturated (0: nothing predicted)
    f_hat_raw_N: float = 0.0   #: before saturation
    horizon: int = 0           #: k = n − the slot predicted from
    u_sqrtW: float = 0.0       #: forward wave sent (wave variables)
    v_sqrtW: float = 0.0       #: backward wave used (wave variables)


class SlaveCommand(NamedTuple):
    """What a slave controller commands over one slot."""

    v_sd_mps: float                #: velocity command applied over the tick
    v_pc_slave_mps: float = 0.0    #: the slave's own correction, v_sd = v_m − v_PC,slave
    alpha_slave: float = 0.0       #: its α_s [m/(N·s)]
    u_sqrtW: float = 0.0           #: forward wave applied, after any filter (wave variables)


class MasterControl:
    """Base of the master side of a controller: observes nothing, corrects nothing.

    Attributes
    ----------
    observer_is_port : the controller's W⁺ is the master port's TDPN ledger,
        booked by the core after the tick (``TdpnPort.book``).
    n_truncated, n_rebooked : counts a predictive controller keeps (ticks whose
        horizon exceeded the history; slots the slave applied differently than
        booked); 0 for the others, so that every run reports the same counts.
    """

    observer_is_port = False
    n_truncated = 0
    n_rebooked = 0

    def receive(self, j: int, pkt: BackwardPacket, E_s_J: float) -> None:
        """The backward packet of a new slot ``j`` (newer than every slot before it).

        ``E_s_J`` is the measured slave-port energy ΔT·Σ f_s·v_sd over slots ≤ j − 1
        of the whole run (every slave process's), the slave side of ``W_true``.
        """

    def step(self, n: int, v_m: float, newest_n: int, port: TdpnPort, tick: Any) -> None:
        """Tick ``n`` with the device velocity: write the correction's fields into ``tick``.

        ``tick`` holds :class:`MasterCorrection`'s defaults, the newest measured force
        ``f_md_N`` and ``horizon``; the base class only books the master port's power.
        """
        tick.P_m_W = tick.f_md_N * v_m

    def book(self, n: int, f_hat: float, v_sd: float, newest_n: int) -> None:
        """Tick ``n`` commanded ``v_sd`` against the predicted ``f_hat`` (skipped ticks too)."""

    def safe(self, n: int, newest_n: int, port: TdpnPort) -> float:
        """Tick ``n`` in the safe state (nothing flows); the observed energy W to record."""
        return 0.0

    def skip(self, n: int, P_m: float, P_s: float, port: TdpnPort) -> float:
        """A missed deadline: the held commands' powers are booked, no correction; W to record."""
        return 0.0

    @property
    def theta(self) -> tuple[float, ...]:
        """The model's parameters [β1 β2 β3 γ1 γ2 γ3] (eq. 9); zeros without a model."""
        return (0.0,) * 6

    @property
    def v_used_sqrtW(self) -> float:
        """The backward wave in use (wave variables), for the record."""
        return 0.0


class SlaveControl:
    """Base of the slave side of a controller: applies ``v_sd = v_m − v_PC`` as sent.

    Attributes
    ----------
    n_guarded : slots on which a denominator guard vetoed the slave's own action.
    guards_output : the slave port's output is bounded by the master's input energy (a TDPN guard), so
        that the guard can also run at the plant's own steps (``controller.plant_rate_guard``,
        docs/design.md §3.16).
    """

    n_guarded = 0
    guards_output = False

    def apply(self, pkt: ForwardPacket) -> None:
        """The packet the slot applies (a missed slot holds the last one applied)."""

    def command(self, f_s: float, v_m: float, v_pc: float, port: TdpnPort) -> SlaveCommand:
        """The command over this slot from the applied packet's ``v_m``, ``v_PC`` and the measured ``f_s``."""
        return SlaveCommand(v_sd_mps=v_m - v_pc)

    def safe(self) -> None:
        """A peer is gone: ``v_sd = 0`` this slot, and no held state survives it."""

    @property
    def wave_out_sqrtW(self) -> float:
        """The backward wave of the last slot, sent in the next backward packet (wave variables)."""
        return 0.0
