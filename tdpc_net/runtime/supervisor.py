"""What the launcher does about faults while a run goes on: events, restarts, the end (docs/faults.md)."""

from __future__ import annotations

import argparse
import logging
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .child import process_command
from .liveliness import PeerWatch

if TYPE_CHECKING:
    from .collector import Collector

log = logging.getLogger("tdpc_net.demo")


STOP_GRACE_S = 1.0


#: how often one role may be restarted in a run
MAX_RESTARTS = 3


#: a process is not restarted when less than this is left of the run
RESTART_MIN_LEFT_S = 3.0


#: a run that ends because a process is gone lets the others settle in the safe state this long
SETTLE_S = 1.0


class Supervisor:
    """What the launcher does about faults while the run goes on (docs/faults.md).

    * a peer's liveliness token going and coming back is an event (``fault: …
      lost`` / ``… back``), timed from the grid start;
    * a child that exits before the end with a non-zero status is an event; a
      slave or relay is restarted into the running run (``--incarnation K``,
      up to :data:`MAX_RESTARTS` times, not in the last
      :data:`RESTART_MIN_LEFT_S`), unless ``--no-restart``; the master is not —
      the controller's state died with it, so the run ends with that message,
      after :data:`SETTLE_S` in which the others are in the safe state (the
      slave's arm comes to rest on the recording).
    """

    def __init__(self, args: argparse.Namespace, session: str, endpoints: dict[str, str], out: Path,
                 children: dict[str, subprocess.Popen], collector: "Collector", events: list[str],
                 stop: threading.Event, t0_real_ns: int, end_real_ns: int):
        self.args, self.session, self.endpoints, self.out = args, session, endpoints, out
        self.children, self.collector, self.events, self.stop = children, collector, events, stop
        self.t0, self.end = t0_real_ns, end_real_ns
        self.restarts = {role: 0 for role in children}
        self.ending_at: float | None = None

    def _t(self) -> str:
        return f"t = {(time.time_ns() - self.t0) / 1e9:.2f} s"

    def liveliness(self, watch: PeerWatch) -> None:
        for role, up in watch.poll():
            if up:
                self.events.append(f"fault: {role} back (liveliness) at {self._t()}")
            elif time.time_ns() < self.end:            # not the normal end of the run
                self.events.append(f"fault: {role} lost (liveliness) at {self._t()}")

    def exits(self) -> None:
        for role, p in list(self.children.items()):
            rc = p.poll()
            if rc in (None, 0) or getattr(p, "handled", False):
                continue
            p.handled = True                           # type: ignore[attr-defined]
            how = f"signal {-rc}" if rc < 0 else f"status {rc}"
            self.events.append(f"fault: {role} exited with {how} at {self._t()}")
            left_s = (self.end - time.time_ns()) / 1e9
            if role == "master":
                why = "the controller's state (observer, estimator) died with it"
            elif self.args.no_restart:
                why = "--no-restart"
            elif self.restarts[role] >= MAX_RESTARTS:
                why = f"already restarted {MAX_RESTARTS} times"
            elif left_s < RESTART_MIN_LEFT_S:
                why = f"only {left_s:.1f} s of the run left"
            else:
                self.restart(role)
                continue
            self.events.append(f"the run ends: {role} is gone and not restarted ({why}); "
                               f"the others stop after {SETTLE_S:g} s in the safe state")
            self.ending_at = time.monotonic() + SETTLE_S

    def due(self) -> bool:
        """A run that ends because a process is gone: the settling time is over."""
        return self.ending_at is not None and time.monotonic() >= self.ending_at

    def restart(self, role: str) -> None:
        self.restarts[role] += 1
        k = self.restarts[role]
        p = subprocess.Popen(process_command(role, self.args, self.session, self.endpoints, self.out, k),
                             stdout=sys.stderr, stdin=subprocess.DEVNULL)
        self.children[role] = p
        self.collector.add_incarnation(role, k)
        self.events.append(f"fault: {role} restarted as pid {p.pid} (incarnation {k}) at {self._t()}")
        log.info(f"{role} pid {p.pid} on {self.endpoints[role]} (restarted)")


def stop_children(children: dict[str, subprocess.Popen], events: list[str]) -> None:
    """SIGTERM whatever still runs, wait up to a second, SIGKILL the rest."""
    for p in children.values():
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE_S
    for role, p in children.items():
        try:
            p.wait(timeout=max(deadline - time.monotonic(), 0.0))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            events.append(f"{role} killed after {STOP_GRACE_S:g} s")
