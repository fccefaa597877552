"""``tdpc-net robot``: the slave arm as a process of its own behind the robot contract (docs/devices.md).

It implements the robot's half with the scenario's slave plant — the built-in arm
and environment, or a MuJoCo model (``slave.plant = "mujoco"``, ``--mujoco MODEL``)
— so that the contract is tested by a real second process and a robot driver has a
template.  Per tick of its own grid (:class:`~tdpc_net.runtime.plant_process.PlantGrid`:
1 kHz, or ``--period``, half a period after the slave's ticks) it:

1. reads the arm and publishes its state: position, velocity, contact force, its
   running ``∫ f_s dt`` and ``∫ v·f_s dt``, and the slot whose command it held over
   the interval that just ended;
2. takes the newest valid command (a ``safe`` one commands rest);
3. advances the plant one period with that command held — where the command
   carries an allowance and the plant has steps of its own (MuJoCo), with the
   slave port's guard at each step (docs/design.md §3.16).

It never waits for the slave: a command that does not arrive is held.  Its own
exact port energy goes into its report (``<out>/robot.json``).
"""

from __future__ import annotations

import argparse
import threading
from typing import Any

from tdpc_net.messages import RobotState
from tdpc_net.scenario import Scenario
from tdpc_net.slave_plant import slave_plant

from . import transport
from .plant_process import PlantGrid, period_of, serve


def run(scenario: Scenario, args: argparse.Namespace) -> int:
    if args.mujoco is not None:
        scenario = scenario.with_overrides({"slave.plant": "mujoco", "slave.mujoco_model": args.mujoco})
    period_s = period_of(args, scenario.timing.dt_s)
    plant = slave_plant(scenario.slave, scenario.environment, period_s)    # a bad model stops here
    report = {"plant": scenario.slave.plant, "model": scenario.slave.mujoco_model}
    return serve("robot", args, lambda k: (k.robot_command, k.robot_state),
                 lambda start, pub: EmulatedRobot(plant, period_s, start, pub=pub, session=args.session), report)


class EmulatedRobot(PlantGrid):
    """The scenario's slave plant on a grid of its own, over the robot contract."""

    kind_in, kind_out = "rcm", "rst"

    def __init__(self, plant: Any, period_s: float, start: dict[str, Any], *, pub: Any, session: str):
        super().__init__(period_s, start, pub=pub, session=session)
        self.plant = plant
        self.impulse_Ns = 0.0                      # ∫ f_s dt since the start
        #: the plant runs the slave port's guard at its own steps when a command asks (MuJoCo's does)
        self.guards = getattr(plant, "guards_steps", False)

    def run(self, commands: transport.ChannelInbox, stop: threading.Event) -> None:
        """Until the grid's end or a stop."""
        self.pacer.stop = stop
        plant, pacer = self.plant, self.pacer
        v_sd = 0.0
        while (tick := pacer.next()) is not None:
            for _ in tick[1]:                      # late: the arm moved on under the held command
                self.step(v_sd)
            # the contract's minimum where the arm applies every command as sent (the slave books v_sd·ΔI);
            # its own work where it may apply less (a guard at its steps)
            self.publish(RobotState(plant.x_s, plant.v_s, plant.f_s_N, self.impulse_Ns, self.applied_n,
                                    bool(plant.in_contact), plant.E_s_cont_J if self.guards else None))
            self.take(commands.drain())
            v_sd = self.hold(lambda held: held.v_sd_mps)
            self.step(v_sd)

    def step(self, v_sd: float) -> None:
        allowance = None if self.held is None else self.held.allowance_J
        if allowance is not None and self.guards:
            self.plant.advance(v_sd, allowance_J=allowance)
        else:
            self.plant.advance(v_sd)
        self.impulse_Ns += self.plant.impulse_Ns

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "E_s_cont_J": self.plant.E_s_cont_J}
