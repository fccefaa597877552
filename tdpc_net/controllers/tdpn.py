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

from typing import TYPE_CHECKING, Any

from .interface import MasterControl, SlaveCommand, SlaveControl

if TYPE_CHECKING:
    from ..port_energy import TdpnPort
    from ..scenario import Scenario


def output_correction(W: float, P: float, y: float, eps2: float, cap: float,
                      dt: float) -> tuple[float, float, bool]:
    """(α, correction, guarded): a port's TDPN correction, the same rule on both sides.

    Only an output (``P < 0``) is corrected, only when the observer is negative,
    and never beyond the output: α = min(−W, ΔT·|P|)/(ΔT·y²), so that the
    dissipation ΔT·α·y² cancels at most the output.  ``y`` is the port's flow —
    ``v_m`` at the master (impedance correction ``f_PC = α_m·v_m``), ``f_s`` at
    the slave (admittance correction ``v_PC = α_s·f_s``).  ``y² < eps2`` (the
    guard) takes no action and says so.  The correction ``α·y`` is returned
    capped to ±``cap``; α as asked (0 without action).
    """
    a, guarded = 0.0, False
    if W < 0.0 and P < 0.0:
        if y * y >= eps2:
            a = min(-W, -dt * P) / (dt * y * y)
        else:
            guarded = True
    c = a * y
    return a, (cap if c > cap else -cap if c < -cap else c), guarded


class TdpnMaster(MasterControl):
    """The master port of the TDPN: impedance correction against the slave's input energy received.

    Its observer is the master port's ledger (``observer_is_port``), which the core
    keeps for every controller and books after the tick.
    """

    observer_is_port = True

    def __init__(self, scenario: Scenario):
        c = scenario.controller
        self.dt_s = scenario.timing.dt_s
        self.eps_v2, self.f_pc_max_N = c.eps_v2, scenario.limits.f_pc_max_N

    def step(self, n: int, v_m: float, newest_n: int, port: TdpnPort, tick: Any) -> None:
        P_m = tick.f_md_N * v_m
        W = port.observe(P_m)
        a_m, f_pc, guarded = output_correction(W, P_m, v_m, self.eps_v2, self.f_pc_max_N, self.dt_s)
        if f_pc != a_m * v_m:             # capped: α as applied
            a_m = f_pc / v_m
        tick.P_m_W, tick.W_J, tick.f_pc_N, tick.alpha_m, tick.guarded = P_m, W, f_pc, a_m, guarded
        tick.case = 1 if W < 0.0 and P_m < 0.0 and not guarded else 0

    def safe(self, n: int, newest_n: int, port: TdpnPort) -> float:
        return port.observe(0.0)

    def skip(self, n: int, P_m: float, P_s: float, port: TdpnPort) -> float:
        return port.observe(P_m)


class TdpnSlave(SlaveControl):
    """The slave port of the TDPN: admittance correction on the *measured* f_s (nothing predicted).

    It corrects the command as sent, ``v_m − v_PC`` (``v_PC = 0`` from the TDPN's own
    master; the predictive one of ``ptdpc-anchored`` from :mod:`tdpc_net.controllers.ptdpc_anchored`).
    ``v_pc_max_mps`` overrides the scenario's cap.
    """

    guards_output = True

    def __init__(self, scenario: Scenario, v_pc_max_mps: float | None = None):
        c = scenario.controller
        self.dt_s = scenario.timing.dt_s
        self.eps_f2 = c.eps_f2
        self.v_pc_max_mps = scenario.limits.v_pc_max_mps if v_pc_max_mps is None else v_pc_max_mps
        self.n_guarded = 0                # W < 0 with f_s² < eps_f2: no action

    def command(self, f_s: float, v_m: float, v_pc: float, port: TdpnPort) -> SlaveCommand:
        # W = E_in,m − E_out,s with the uncorrected output of the command as sent
        v_cmd = v_m - v_pc
        P = -f_s * v_cmd
        if P >= 0.0 or (W := port.observe(P)) >= 0.0:     # an input, or an output the budget covers
            return SlaveCommand(v_sd_mps=v_cmd)
        _, v_pc_slave, guarded = output_correction(W, P, f_s, self.eps_f2, self.v_pc_max_mps, self.dt_s)
        self.n_guarded += guarded
        if guarded:                       # too small a force to correct through: the debt is carried
            return SlaveCommand(v_sd_mps=v_cmd)
        return SlaveCommand(v_sd_mps=v_cmd - v_pc_slave, v_pc_slave_mps=v_pc_slave,
                            alpha_slave=v_pc_slave / f_s)      # α as applied
