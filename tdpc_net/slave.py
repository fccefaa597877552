"""The slave core: slave arm + velocity loop + environment, with a playout buffer.

Each slave tick m serves *slot* n = m − D (DESIGN §1.2): it applies packet n,
which the master sent D ticks earlier, so that under delay jitter smaller than
the buffer the alignment stays exact.  A tick is two calls, so that even a
zero-delay loop is causal:

* :meth:`SlaveCore.measure` samples ``f_s`` and ``v_s`` at the start of slot n
  (before packet n is applied) and returns the backward packet for slot n;
* :meth:`SlaveCore.actuate` takes the forward packets that arrived, applies
  packet n (or holds the previous command if it is missing: a missed slot),
  and advances the plant one tick.  With ``safe=True`` (a peer is gone,
  DESIGN §2.2) it applies ``v_sd = 0`` instead: the velocity loop brings the
  arm to rest, and the port does no work.

No clock and no network: the caller gives ``m`` and the inbox.
"""

from __future__ import annotations

from typing import Iterable, NamedTuple

from .messages import BackwardPacket, ForwardPacket
from .scenario import Scenario
from .slave_plant import SlavePlant


class SlaveTick(NamedTuple):
    """Everything worth logging about one slave tick (SI units in the names)."""

    m: int                 #: slave tick
    n: int                 #: slot served, m − D
    applied_n: int         #: packet whose command was applied (−1: none yet)
    missed: bool           #: packet n was not there in time; previous command held
    v_m_mps: float         #: v_m of the applied packet
    v_pc_mps: float        #: v_PC of the applied packet
    v_sd_mps: float        #: command applied over the tick
    f_s_N: float           #: environment force at the start of the slot
    v_s_mps: float
    x_s_m: float
    E_s_cont_J: float      #: ∫ f_s v_sd dt up to the start of the slot
    E_s_J: float           #: ΔT·Σ_{i≤n} f_s(i)·v_sd(i), packet-indexed slave-port energy
    safe: bool             #: a peer is gone: v_sd = 0 whatever arrived


SLAVE_FIELDS = SlaveTick._fields


class SlaveCore:
    """Slave side of the teleoperator; see the module docstring for one tick.

    Parameters
    ----------
    scenario : the validated scenario (plants, ΔT, playout D).
    playout_ticks : D, overriding the scenario's (e.g. chosen from a delay profile).
    """

    def __init__(self, scenario: Scenario, playout_ticks: int | None = None):
        self.dt_s = scenario.timing.dt_s
        self.playout_ticks = scenario.playout_ticks if playout_ticks is None else playout_ticks
        self.plant = SlavePlant(scenario.slave, scenario.environment, self.dt_s)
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

    def measure(self, m: int) -> BackwardPacket | None:
        """Sample slot ``m − D``; ``None`` before slot 0 (the arm is at rest)."""
        n = m - self.playout_ticks
        if n < 0:
            return None
        p = self.plant
        return BackwardPacket(n, p.f_s_N, p.v_s, self.applied_n, self.v_sd_mps,
                              self.E_s_J, p.E_s_cont_J)

    def actuate(self, m: int, inbox: Iterable[ForwardPacket] = (), *, safe: bool = False) -> SlaveTick:
        """Apply slot ``m − D`` with the packets that arrived, and advance one tick.

        ``safe``: a peer is gone; packet n is consumed but not applied, ``v_sd = 0``.
        """
        n = m - self.playout_ticks
        buf = self._buffer
        for pkt in inbox:
            if pkt.n < n:
                self.n_late += 1
            elif pkt.n > m:                 # the master cannot have sent it yet
                self.n_from_future += 1
            elif pkt.n in buf:
                self.n_duplicate += 1
            else:
                buf[pkt.n] = pkt
        pkt = buf.pop(n, None)
        missed = False
        if safe:
            self.v_m_mps = self.v_pc_mps = self.v_sd_mps = 0.0
            self.n_safe += 1
        elif pkt is not None:
            self.applied_n, self.v_m_mps, self.v_pc_mps = pkt.n, pkt.v_m_mps, pkt.v_pc_mps
            self.v_sd_mps = pkt.v_m_mps - pkt.v_pc_mps
        elif n >= 0:
            missed = True
            self.n_missed += 1
        p = self.plant
        f_s, v_s, x_s, E_s_cont = p.f_s_N, p.v_s, p.x_s, p.E_s_cont_J
        self.E_s_J += self.dt_s * f_s * self.v_sd_mps
        p.advance(self.v_sd_mps)
        return SlaveTick(m, n, self.applied_n, missed, self.v_m_mps, self.v_pc_mps,
                         self.v_sd_mps, f_s, v_s, x_s, E_s_cont, self.E_s_J, safe)
