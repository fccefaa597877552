"""The master process's side of the device contract (docs/devices.md).

Before each tick the master takes every device state that arrived on
``tdpc/<session>/device/state`` into its :class:`~tdpc_net.device.ExternalDevice`;
after the tick it publishes the force to display on ``…/device/force``.  A device
silent for ``master.device_timeout_s`` puts the master in its safe state (zero force,
no packet, nothing booked that did not flow: :meth:`tdpc_net.master.MasterCore.safe`)
until it is heard from again (:class:`~tdpc_net.runtime.state_link.StateLink`).
"""

from __future__ import annotations

from typing import Any

from tdpc_net.messages import DeviceForce

from .state_link import StateLink


class DeviceLink(StateLink):
    """The device's two keys, seen from the master's tick loop."""

    name, kind_in, kind_out = "device", "dst", "dfc"

    def command(self, n: int, rec: Any) -> DeviceForce:
        """The force of tick ``n`` from its record (0 and ``safe`` in the safe state)."""
        return DeviceForce(n, 0.0 if rec.safe else rec.f_m_N, rec.safe)

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "unknown_force": self.plant.n_unknown_force, "E_m_cont_J": self.plant.E_m_cont_J}
