"""The master process's side of the live operator (docs/devices.md).

With ``[operator] excitation = "live"`` the hand model tracks a command that
arrives on ``tdpc/<session>/operator/intent`` — from the operator page, a script,
a gamepad reader — at any rate.  Before each tick the master validates what
arrived (an invalid frame is dropped and counted by reason) and holds the newest
sample, by the sender's stamp, over the tick
(:class:`~tdpc_net.excitation.HeldLiveCommand`): every energy stays exact.  Each
sample's latency — from the sender's stamp to the tick that takes it — goes into
the report and, with the sample, into the recording (``/operator/intent``).  Every
:data:`DISPLAY_PERIOD_S` the master publishes on ``…/operator/display`` what a
person at the page is shown: the force at the device, both positions, W⁺.
"""

from __future__ import annotations

import time
from array import array
from typing import Any

import numpy as np

from tdpc_net import wire
from tdpc_net.excitation import HeldLiveCommand
from tdpc_net.histogram import LogHistogram
from tdpc_net.io.recorder import Recorder
from tdpc_net.master import MasterCore
from tdpc_net.messages import OperatorDisplay

from . import transport

#: how often the master publishes the page's display
DISPLAY_PERIOD_S = 0.02
#: the recording's entity of the command's samples
INTENT_PATH = "/operator/intent"
INTENT_FIELDS = ("x_cmd_m", "v_cmd_mps", "latency_s")


class IntentLink:
    """The live command's two keys, seen from the master's tick loop.

    Parameters
    ----------
    zsession, keys : the master's Zenoh session and the run's keys.
    core : the master core (its plant holds ``command``; the display reads the slave's position).
    command : the held live command the plant integrates.
    recorder : the master's spool.
    t0_ns, dt_ns : the grid start (realtime) and ΔT.
    stamp_ns : the clock the master stamps its frames with; ``src`` its identity on the wire.
    """

    name = "operator"

    def __init__(self, zsession: Any, keys: transport.Keys, core: MasterCore, command: HeldLiveCommand,
                 recorder: Recorder, *, t0_ns: int, dt_ns: int, stamp_ns: Any, src: int):
        self.session, self.core, self.command, self.recorder = keys.session, core, command, recorder
        self.t0_ns, self.stamp_ns, self.src = t0_ns, stamp_ns, src
        self.inbox = transport.ChannelInbox(zsession, keys.operator_intent)
        self.pub = transport.publisher(zsession, keys.operator_display)
        self.display_every = max(1, round(DISPLAY_PERIOD_S * 1e9 / dt_ns))
        self.not_before_ns = t0_ns - transport.STAMP_SLACK_NS
        self.received = self.invalid = self.stale = self.sent = 0
        self.reasons: dict[str, int] = {}
        self.newest_ns = -1
        self.latency = LogHistogram()
        self.log = {k: array("d") for k in ("x", "v", "latency_s")}
        self.log_stamp = array("q")
        recorder.names(INTENT_PATH, INTENT_FIELDS)

    def _reject(self, reason: str) -> None:
        self.invalid += 1
        self.reasons[reason] = self.reasons.get(reason, 0) + 1

    def before(self, n: int) -> bool:
        """Hold the newest sample that arrived for tick ``n``; never a reason for the safe state."""
        now = time.time_ns()
        for frame in self.inbox.drain():
            try:
                s = wire.decode(frame, session=self.session, kind="opi").body
            except wire.InvalidMessage as exc:
                self._reject(exc.reason)
                continue
            if s.stamp_ns < self.not_before_ns or s.stamp_ns > now + transport.STAMP_SLACK_NS:
                self._reject("stamped before this run" if s.stamp_ns < self.not_before_ns else "stamped in the future")
                continue
            self.received += 1
            lat = now - s.stamp_ns
            self.latency.add_one(lat)
            for key, value in (("x", s.x_cmd_m), ("v", s.v_cmd_mps), ("latency_s", lat / 1e9)):
                self.log[key].append(value)
            self.log_stamp.append(s.stamp_ns)
            if s.stamp_ns > self.newest_ns:
                self.newest_ns = s.stamp_ns
                self.command.hold(s.x_cmd_m, s.v_cmd_mps)
            else:
                self.stale += 1                      # older than the one held: recorded, not applied
        return False

    def after(self, n: int, rec: Any) -> None:
        """Publish the display every :data:`DISPLAY_PERIOD_S`."""
        if n % self.display_every:
            return
        body = OperatorDisplay(n, rec.f_m_N, rec.x_m_m, self.core.x_s_m, rec.W_plus_J, self.command.x_m)
        self.pub.put(wire.encode("opd", self.session, self.sent, self.stamp_ns(), body, self.src))
        self.sent += 1

    def queue(self, final: bool = False) -> None:
        """The samples since the last call into the recording (in the loop's idle time)."""
        if not self.log_stamp or (len(self.log_stamp) < 64 and not final):
            return
        stamp = np.array(self.log_stamp, dtype=np.int64)
        values = np.column_stack([np.array(self.log[k], dtype=np.float64) for k in ("x", "v", "latency_s")])
        self.recorder.queue(INTENT_PATH, values, time_ns=stamp - self.t0_ns, wall_ns=stamp)
        for a in self.log.values():
            del a[:]
        del self.log_stamp[:]

    def summary(self) -> dict[str, Any]:
        return {"received": self.received, "invalid": self.invalid, "invalid_reasons": self.reasons,
                "stale": self.stale, "display_sent": self.sent, "latency_us": self.latency.summary(1e-3)}

    def undeclare(self) -> None:
        self.inbox.undeclare()
