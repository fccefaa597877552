"""The slave process's side of the robot contract (docs/devices.md).

Before each tick the slave takes every robot state that arrived on
``tdpc/<session>/robot/state`` into its :class:`~tdpc_net.robot.ExternalRobot`;
after the tick it publishes the velocity command of the slot on ``…/robot/command``.
A robot silent for ``slave.robot_timeout_s`` puts the slave in its safe state (the
command 0, ``safe`` frames) until it is heard from again
(:class:`~tdpc_net.runtime.state_link.StateLink`).
"""

from __future__ import annotations

from typing import Any

from tdpc_net.messages import RobotCommand

from .state_link import StateLink


class RobotLink(StateLink):
    """The robot's two keys, seen from the slave's tick loop."""

    name, kind_in, kind_out = "robot", "rst", "rcm"

    def command(self, m: int, rec: Any) -> RobotCommand | None:
        """The command of slot ``rec.n`` (none before slot 0; 0 and ``safe`` in the safe state)."""
        if rec.n < 0:
            return None
        return RobotCommand(rec.n, 0.0 if rec.safe else rec.v_sd_mps, rec.safe)

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "unknown_command": self.plant.n_unknown_command,
                "E_s_cont_J": self.plant.E_s_cont_J}
