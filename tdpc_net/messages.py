"""The two packets that cross the network, as the cores see them (docs/design.md §1.2).

Everything is indexed by the master sample index ``n``.  Transport adds its own
envelope (session, sequence number, stamps); the cores need only these fields.
"""

from __future__ import annotations

from typing import NamedTuple


class ForwardPacket(NamedTuple):
    """Master → slave, sent at master tick ``n``; the slave applies ``v_m − v_pc``."""

    n: int
    v_m_mps: float
    v_pc_mps: float
    E_in_J: float = 0.0     #: master-port input energy through tick n (TDPN; monotone)
    u_sqrtW: float = 0.0    #: forward wave variable u(n) (``wave``), √W


class BackwardPacket(NamedTuple):
    """Slave → master for slot ``n`` (the slave tick at which packet n is due).

    ``f_s_N`` and ``v_s_mps`` are measured at the start of slot n, before packet n
    is applied, so they depend on v_sd up to slot n−1 only (the strictly causal
    ARX model of eq. (9)).  Because the measurement is sent before packet n is
    applied, the message reports what the slave *applied* over the previous slot:
    ``prev_applied_n`` (the packet index whose value was used there, a held older
    one after a late packet, −1 before the first) and ``prev_v_sd_mps``.
    ``E_s_J`` is the slave's packet-indexed port energy ΔT·Σ f_s(i)·v_sd(i) over
    slots i ≤ n−1, and ``E_s_cont_J`` its continuous-time port energy so far:
    with them the master's confirmed W_true survives lost messages.
    ``E_in_J`` is the slave-port input energy over slots i ≤ n−1 (TDPN,
    monotone), ``prev_v_sqrtW`` the backward wave variable of slot n−1
    (``wave``) and ``E_out_J`` the slave-port output energy over the same slots,
    in the same ledger as ``E_in_J`` (:mod:`tdpc_net.port_energy`): the master's
    count of what the slaves took out never mixes a sampled ``E_s`` with an
    exact ``E_in``.  ``x_s_m`` is the slave's measured position, for a display
    of where the slave is (docs/devices.md); no controller uses it.
    """

    n: int
    f_s_N: float
    v_s_mps: float
    prev_applied_n: int
    prev_v_sd_mps: float
    E_s_J: float
    E_s_cont_J: float
    E_in_J: float = 0.0
    prev_v_sqrtW: float = 0.0
    E_out_J: float = 0.0
    x_s_m: float = 0.0      #: the slave's measured position at the start of slot n (what its encoder reads)


class DeviceState(NamedTuple):
    """Device → master: the handle as the device read it (docs/devices.md).

    ``applied_n`` is the tick ``n`` of the force frame the device displayed over
    the interval that ended at this reading (−1: none yet, no force), so that the
    master books the port's energy ``f_m(applied_n)·Δx_m`` exactly under the
    device's zero-order hold.  ``f_h_N`` is the measured hand force, NaN when
    the device does not measure it.
    """

    x_m_m: float
    v_m_mps: float
    f_h_N: float
    applied_n: int


class DeviceForce(NamedTuple):
    """Master → device: the force to display from master tick ``n`` on (docs/devices.md).

    ``safe``: the master is in its safe state (a peer or the device gone); the
    force is 0 and the device may do what its own safety asks.
    """

    n: int
    f_m_N: float
    safe: bool = False


class OperatorIntent(NamedTuple):
    """Operator → master: a sample of the live command (docs/devices.md), held until the next.

    ``stamp_ns`` is when the page (or whatever sent it) took the sample, on the
    realtime clock: the master records its latency from there.
    """

    x_cmd_m: float
    v_cmd_mps: float
    stamp_ns: int


class OperatorDisplay(NamedTuple):
    """Master → operator: what a person at the page is shown, at master tick ``n`` (docs/devices.md)."""

    n: int
    f_m_N: float       #: the force the operator would feel at the device
    x_m_m: float       #: the master device's position
    x_s_m: float       #: the slave's position as it arrived (measured, a round trip late)
    W_J: float         #: the passivity observer W⁺
    x_cmd_m: float     #: the command the hand follows


class RobotState(NamedTuple):
    """Robot → slave process: the arm as the robot (or a physics engine) read it (the robot contract, docs/devices.md).

    ``impulse_Ns`` is the robot's running integral of its measured contact force,
    ``∫ f_s dt`` since it started, and ``applied_n`` the slot whose velocity command
    it held over the interval that ended at this reading (−1: none yet), so that
    the slave books the port's energy ``v_sd(applied_n)·ΔI`` exactly under the
    robot's zero-order hold of the command — or, where the robot reports it, ``ΔW``
    of ``work_J``, its own running ``∫ v·f_s dt`` with the setpoint it applied (a
    robot that cuts its setpoint within a command, ``allowance_J``, must).
    """

    x_s_m: float
    v_s_mps: float
    f_s_N: float
    impulse_Ns: float
    applied_n: int
    contact: bool
    work_J: float | None = None


class RobotCommand(NamedTuple):
    """Slave process → robot: the velocity to hold from slot ``n`` on (``safe``: come to rest).

    ``allowance_J`` (``controller.plant_rate_guard``, docs/design.md §3.16): the master's input
    energy the slave has received, which the robot's outputs at the port — its ``work_J`` where
    positive, netted over each command it held — must never exceed; ``None``: no guard asked.
    """

    n: int
    v_sd_mps: float
    safe: bool = False
    allowance_J: float | None = None
