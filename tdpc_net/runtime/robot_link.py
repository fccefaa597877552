"""The slave process's side of the robot contract (docs/devices.md).

Before each tick the slave takes every robot state that arrived on
``tdpc/<session>/robot/state`` into its :class:`~tdpc_net.robot.ExternalRobot`;
after the tick it publishes the velocity command of the slot on ``…/robot/command``.
A robot silent for ``slave.robot_timeout_s`` puts the slave in its safe state (the
command 0, ``safe`` frames) until it is heard from again
(:class:`~tdpc_net.runtime.state_link.StateLink`).  Every state taken goes into the
recording as the robot reported it (``/robot/state``, on the slave tick that took it
and at the robot's stamp), beside the slave's ticks.
"""

from __future__ import annotations

from array import array
from typing import Any

import numpy as np

from tdpc_net import wire
from tdpc_net.io.entities import ROBOT_STATE
from tdpc_net.io.recorder import Recorder
from tdpc_net.messages import RobotCommand

from .state_link import StateLink

#: the series of the recording's entity of the robot's states (``ROBOT_STATE``)
STATE_FIELDS = ("x_s_m", "v_s_mps", "f_s_N", "impulse_Ns", "applied_n", "contact", "age_s")
#: states kept before they are queued into the recording
QUEUE_ROWS = 256


class RobotLink(StateLink):
    """The robot's two keys, seen from the slave's tick loop; its states into ``recorder`` (``t0_ns``: the
    grid's start on the realtime clock)."""

    name, kind_in, kind_out = "robot", "rst", "rcm"

    def __init__(self, *args: Any, recorder: Recorder, t0_ns: int, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.recorder, self.t0_ns = recorder, t0_ns
        self.rows = array("d")
        self.row_tick, self.row_stamp = array("q"), array("q")
        recorder.names(ROBOT_STATE, STATE_FIELDS)

    def took(self, n: int, env: wire.Envelope) -> None:
        s = env.body
        self.rows.extend((s.x_s_m, s.v_s_mps, s.f_s_N, s.impulse_Ns, s.applied_n, s.contact,
                          (self.stamp_ns() - env.stamp_ns) / 1e9))
        self.row_tick.append(n)
        self.row_stamp.append(env.stamp_ns)

    def queue(self, final: bool = False) -> None:
        """The states since the last call into the recording (in the loop's idle time)."""
        if not self.row_tick or (len(self.row_tick) < QUEUE_ROWS and not final):
            return
        values = np.frombuffer(self.rows, dtype=np.float64).reshape(-1, len(STATE_FIELDS)).copy()
        stamp = np.array(self.row_stamp, dtype=np.int64)
        self.recorder.queue(ROBOT_STATE, values, tick=np.array(self.row_tick, dtype=np.int64),
                            time_ns=stamp - self.t0_ns, wall_ns=stamp)
        del self.rows[:], self.row_tick[:], self.row_stamp[:]

    def command(self, m: int, rec: Any) -> RobotCommand | None:
        """The command of slot ``rec.n`` (none before slot 0; 0 and ``safe`` in the safe state)."""
        if rec.n < 0:
            return None
        return RobotCommand(rec.n, 0.0 if rec.safe else rec.v_sd_mps, rec.safe, self.plant.allowance_J)

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "unknown_command": self.plant.n_unknown_command,
                "E_s_cont_J": self.plant.E_s_cont_J}
