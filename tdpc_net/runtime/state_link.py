"""A process's link to a plant that is a process of its own: its states in, its commands out (docs/devices.md).

The master's device (:mod:`tdpc_net.runtime.device_link`) and the slave's robot
(:mod:`tdpc_net.runtime.robot_link`) are one pattern: before each tick the loop takes
every state that arrived — decoded and validated like every frame, an invalid one
dropped and counted by reason — into the core's plant (``take``; a new sender
process after a silence is ``restarted``); a plant silent for its timeout puts the
loop in its safe state until it is heard from again, both changes events of the
report; after the tick the loop publishes the command.  The loop never waits for
the plant: its grid is its own.
"""

from __future__ import annotations

import time
from typing import Any, Callable

from tdpc_net import wire
from tdpc_net.histogram import LogHistogram

from . import transport


class StateLink:
    """A plant process's two keys, seen from a tick loop; a subclass names them and builds the command.

    Parameters
    ----------
    zsession : the process's Zenoh session.
    state_key, command_key : where the states come and the commands go.
    plant : the core's plant fed by the states (``take``, ``lost``, ``restarted``).
    report : the process's report; ``<name>_events`` goes into it.
    rx_counter : builds the receive counter of the states, given the plant's losses
        (:class:`tdpc_net.runtime.endpoint.RxCounter`).
    stamp_ns : the clock the process stamps its frames with; ``src`` its identity on the wire.
    """

    name = ""
    kind_in = kind_out = ""

    def __init__(self, zsession: Any, session: str, state_key: str, command_key: str, plant: Any,
                 report: dict[str, Any], *, rx_counter: Callable[[Callable[[], int]], Any],
                 stamp_ns: Callable[[], int], src: int):
        self.session, self.plant, self.stamp_ns, self.src = session, plant, stamp_ns, src
        self.inbox = transport.ChannelInbox(zsession, state_key)
        self.pub = transport.publisher(zsession, command_key)
        self.events: list[dict[str, Any]] = report.setdefault(f"{self.name}_events", [])
        self.n_lost = 0                # times the plant went silent
        self.lost = False
        self.safe_ticks = 0            # ticks in the safe state because of it
        self.sent = 0
        self.rx = rx_counter(lambda: self.n_lost)
        #: the newest reading's age at the tick that takes it (its stamp to the tick)
        self.state_age = LogHistogram()

    def command(self, n: int, rec: Any) -> Any:
        """The command frame's body of tick ``n`` from its record, or None (nothing to send)."""
        raise NotImplementedError

    def took(self, n: int, env: wire.Envelope) -> None:
        """A valid state arrived for tick ``n`` (a subclass may record it)."""

    def before(self, n: int) -> bool:
        """Take the states that arrived into the plant; whether tick ``n`` runs safe (the plant is silent)."""
        accept, rx = self.rx.accept, self.rx
        states: list[tuple[int, Any]] = []
        newest = None
        for frame in self.inbox.drain():
            restarts = rx.restarts
            env = accept(frame, self.session, self.kind_in)
            if env is None:
                continue
            if rx.restarts != restarts:       # a new plant process: what its predecessor sent is past
                self.plant.take(n, states)
                self.plant.restarted()
                states.clear()
                newest = None
            states.append((env.seq, env.body))
            self.took(n, env)
            if newest is None or env.seq > newest.seq:
                newest = env
        self.plant.take(n, states)
        if newest is not None:            # how old the reading the tick uses is: the transport's part
            self.state_age.add_one(self.stamp_ns() - newest.stamp_ns)
        lost = self.plant.lost(n)
        if lost != self.lost:
            self.lost = lost
            self.n_lost += lost
            self.events.append({"tick": n, self.name: "lost" if lost else "back", "wall_ns": time.time_ns()})
            if not lost:
                self.rx.resumed = False        # a silent plant back is not a fault of the frames
        self.safe_ticks += lost
        return lost

    def after(self, n: int, rec: Any) -> None:
        """Send tick ``n``'s command."""
        body = self.command(n, rec)
        if body is not None:
            self.pub.put(wire.encode(self.kind_out, self.session, self.sent, self.stamp_ns(), body, self.src))
            self.sent += 1

    def queue(self, final: bool = False) -> None:
        """Nothing of its own to record: the core's ticks hold the plant's readings."""

    def summary(self) -> dict[str, Any]:
        p = self.plant
        return {"rx": self.rx.summary(), "sent": self.sent, "states": p.n_states, "stale": p.n_stale,
                "restarts": p.n_restarts, "gaps": p.n_gaps, "lost": self.n_lost, "safe_ticks": self.safe_ticks,
                "state_age_us": self.state_age.summary(1e-3)}

    def undeclare(self) -> None:
        self.inbox.undeclare()
