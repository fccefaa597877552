"""The master process's side of the device contract (docs/devices.md).

Before each tick the master takes every device state that arrived on
``tdpc/<session>/device/state`` — decoded and validated like every frame, an
invalid one dropped and counted by reason — into its
:class:`~tdpc_net.device.ExternalDevice`; after the tick it publishes the force
to display on ``…/device/force``.  A device silent for ``master.device_timeout_s``
puts the master in its safe state (zero force, no packet, nothing booked that did
not flow: :meth:`tdpc_net.master.MasterCore.safe`) until it is heard from again;
both changes are events of the master's report.  The master never waits for the
device: its grid is its own.
"""

from __future__ import annotations

import time
from typing import Any, Callable

from tdpc_net.device import ExternalDevice
from tdpc_net.messages import DeviceForce
from tdpc_net import wire

from . import transport


class DeviceLink:
    """The device's two keys, seen from the master's tick loop.

    Parameters
    ----------
    zsession : the master's Zenoh session.
    keys : the run's keys.
    plant : the master core's :class:`~tdpc_net.device.ExternalDevice`.
    report : the master's report; ``device_events`` goes into it.
    rx_counter : builds the receive counter of the states, given the device's losses
        (:class:`tdpc_net.runtime.endpoint.RxCounter`).
    stamp_ns : the clock the master stamps its frames with.
    src : the master's identity on the wire.
    """

    def __init__(self, zsession: Any, keys: transport.Keys, plant: ExternalDevice, report: dict[str, Any], *,
                 rx_counter: Callable[[Callable[[], int]], Any], stamp_ns: Callable[[], int], src: int):
        self.session, self.plant, self.stamp_ns, self.src = keys.session, plant, stamp_ns, src
        self.inbox = transport.ChannelInbox(zsession, keys.device_state)
        self.pub = transport.publisher(zsession, keys.device_force)
        self.events: list[dict[str, Any]] = report.setdefault("device_events", [])
        self.n_lost = 0                # times the device went silent
        self.lost = False
        self.safe_ticks = 0            # ticks in the safe state because of the device
        self.sent = 0
        self.rx = rx_counter(lambda: self.n_lost)

    def before(self, n: int) -> bool:
        """Take the states that arrived into the plant; whether tick ``n`` runs safe (the device is silent)."""
        accept, states = self.rx.accept, []
        for frame in self.inbox.drain():
            env = accept(frame, self.session, "dst")
            if env is not None:
                states.append((env.seq, env.body))
        self.plant.take(n, states)
        lost = self.plant.lost(n)
        if lost != self.lost:
            self.lost = lost
            self.n_lost += lost
            self.events.append({"tick": n, "device": "lost" if lost else "back", "wall_ns": time.time_ns()})
            if not lost:
                self.rx.resumed = False        # a silent device back is not a fault of the frames
        self.safe_ticks += lost
        return lost

    def after(self, n: int, f_m_N: float, safe: bool) -> None:
        """Send the force of tick ``n`` (0 and ``safe`` in the safe state)."""
        body = DeviceForce(n, 0.0 if safe else f_m_N, safe)
        self.pub.put(wire.encode("dfc", self.session, self.sent, self.stamp_ns(), body, self.src))
        self.sent += 1

    def summary(self) -> dict[str, Any]:
        p = self.plant
        return {"rx": self.rx.summary(), "sent": self.sent, "states": p.n_states, "stale": p.n_stale,
                "gaps": p.n_gaps, "unknown_force": p.n_unknown_force, "lost": self.n_lost,
                "safe_ticks": self.safe_ticks, "E_m_cont_J": p.E_m_cont_J}

    def undeclare(self) -> None:
        self.inbox.undeclare()
