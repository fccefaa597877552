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

import numpy as np

from tdpc_net.device import ExternalDevice
from tdpc_net.histogram import LogHistogram
from tdpc_net.messages import DeviceForce, DeviceState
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

    name = "device"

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
        #: the newest reading's age at the tick that takes it (its stamp to the tick)
        self.state_age = LogHistogram()

    def before(self, n: int) -> bool:
        """Take the states that arrived into the plant; whether tick ``n`` runs safe (the device is silent)."""
        accept, rx = self.rx.accept, self.rx
        states: list[tuple[int, DeviceState]] = []
        newest = None
        for frame in self.inbox.drain():
            restarts = rx.restarts
            env = accept(frame, self.session, "dst")
            if env is None:
                continue
            if rx.restarts != restarts:       # a new device process: what its predecessor sent is past
                self.plant.take(n, states)
                self.plant.restarted()
                states.clear()
                newest = None
            states.append((env.seq, env.body))
            if newest is None or env.seq > newest.seq:
                newest = env
        self.plant.take(n, states)
        if newest is not None:            # how old the reading the tick controls with is: the transport's part
            self.state_age.add(np.array([self.stamp_ns() - newest.stamp_ns], dtype=np.int64))
        lost = self.plant.lost(n)
        if lost != self.lost:
            self.lost = lost
            self.n_lost += lost
            self.events.append({"tick": n, "device": "lost" if lost else "back", "wall_ns": time.time_ns()})
            if not lost:
                self.rx.resumed = False        # a silent device back is not a fault of the frames
        self.safe_ticks += lost
        return lost

    def after(self, n: int, rec: Any) -> None:
        """Send the force of tick ``n`` from its record (0 and ``safe`` in the safe state)."""
        body = DeviceForce(n, 0.0 if rec.safe else rec.f_m_N, rec.safe)
        self.pub.put(wire.encode("dfc", self.session, self.sent, self.stamp_ns(), body, self.src))
        self.sent += 1

    def queue(self, final: bool = False) -> None:
        """Nothing of its own to record: the master's ticks hold the device's readings."""

    def summary(self) -> dict[str, Any]:
        p = self.plant
        return {"rx": self.rx.summary(), "sent": self.sent, "states": p.n_states, "stale": p.n_stale,
                "restarts": p.n_restarts,
                "gaps": p.n_gaps, "unknown_force": p.n_unknown_force, "lost": self.n_lost,
                "safe_ticks": self.safe_ticks, "E_m_cont_J": p.E_m_cont_J,
                "state_age_us": self.state_age.summary(1e-3)}

    def undeclare(self) -> None:
        self.inbox.undeclare()
