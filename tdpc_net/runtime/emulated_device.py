"""``tdpc-net device``: the emulated master device, a process of its own behind the device contract.

It implements the device's half of docs/devices.md with the scenario's own
operator and device model (:mod:`tdpc_net.master_plant`): the hand follows the
scenario's command, the handle moves under the hand and the displayed force.  Per
tick of its own grid (:class:`~tdpc_net.runtime.plant_process.PlantGrid`: 1 kHz, a
haptic device's servo rate, or ``--period``, half a period after the master's ticks,
so that the two never read and write at the same instant) it:

1. reads the handle and publishes its state: ``x_m``, ``v_m``, the hand force, and
   the tick ``n`` of the force it displayed over the interval that just ended;
2. takes the newest valid force frame that arrived (a ``safe`` one displays 0);
3. advances the model one period with that force held (a zero-order hold).

It never waits for the master: a force that does not arrive is held.  Its own
exact port energy ``∫ f_m v_m dt`` goes into its report (``<out>/device.json``),
beside the counts of what it sent and received, so that the master's ledger,
booked from the reported positions, can be checked against the device's.
A template for a real device's node: the loop is the contract, the model the part
a device replaces with its encoder and its motor.
"""

from __future__ import annotations

import argparse
import threading
from typing import Any

from tdpc_net.master_plant import master_plant
from tdpc_net.messages import DeviceState
from tdpc_net.scenario import Scenario

from . import transport
from .plant_process import PlantGrid, period_of, serve


def run(scenario: Scenario, args: argparse.Namespace) -> int:
    period_s = period_of(args, scenario.timing.dt_s)
    return serve("device", args, lambda k: (k.device_force, k.device_state),
                 lambda start, pub: EmulatedDevice(scenario, period_s, start, pub=pub, session=args.session), {})


class EmulatedDevice(PlantGrid):
    """The scenario's operator and device on a grid of their own, over the device contract."""

    kind_in, kind_out = "dfc", "dst"

    def __init__(self, scenario: Scenario, period_s: float, start: dict[str, Any], *, pub: Any, session: str):
        super().__init__(period_s, start, pub=pub, session=session)
        self.plant = master_plant(scenario.operator, scenario.master, period_s, scenario.excitation)

    def run(self, forces: transport.ChannelInbox, stop: threading.Event) -> None:
        """Until the grid's end or a stop."""
        self.pacer.stop = stop
        plant, pacer, period = self.plant, self.pacer, self.period_s
        f_m = 0.0
        while (tick := pacer.next()) is not None:
            j, skipped = tick
            for i in skipped:                     # late: the handle moved on under the held force
                plant.sample((i + 0.5) * period)
                plant.advance(f_m)
            x, v, _, _, f_h = plant.sample((j + 0.5) * period)
            self.publish(DeviceState(x, v, f_h, self.applied_n))   # the force held over the interval just ended
            self.take(forces.drain())
            f_m = self.hold(lambda held: held.f_m_N)
            plant.advance(f_m)

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "E_m_cont_J": self.plant.E_m_cont_J,
                "force_age_us": self.command_age.summary(1e-3)}
