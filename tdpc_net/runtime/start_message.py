"""The start message: the launcher's grid start, and how a process waits for it (docs/runtime.md)."""

from __future__ import annotations

import threading
import time
from typing import Any, Callable

from tdpc_net import wire

from .transport import Inbox, Keys, publisher


class StartService:
    """The launcher's side of ``start``: publish it, and answer a late joiner's query.

    A process restarted into a running run asks ``…/ctl/start`` (a Zenoh get)
    and joins the grid at its next tick (:func:`join_tick`).  The queryable's
    callback only replies with the frame it already holds.
    """

    def __init__(self, session: Any, keys: "Keys"):
        self.session, self.keys = session, keys
        self.frame: bytes | None = None
        self._pub = publisher(session, keys.ctl_start)
        self._queryable = session.declare_queryable(keys.ctl_start, self._answer)

    def _answer(self, query: Any) -> None:
        if self.frame is not None:
            query.reply(self.keys.ctl_start, self.frame)

    def start(self, *, dt_ns: int, n_ticks: int, playout_ticks: int, margin_s: float) -> int:
        """Publish the run's ``start``, its grid start ``margin_s`` ahead; returns ``t0`` [ns, realtime]."""
        t0 = time.time_ns() + int(margin_s * 1e9)
        body = {"cmd": "start", "t0_ns": t0, "dt_ns": dt_ns, "n_ticks": n_ticks, "playout_ticks": playout_ticks}
        self.frame = wire.encode("ctl", self.keys.session, 0, time.time_ns(), body)
        for _ in range(3):                   # idempotent: a process takes the first it sees
            self._pub.put(self.frame)
        return t0

    def close(self) -> None:
        self._queryable.undeclare()


def wait_for_start(inbox: Inbox, session: str, stop: threading.Event, timeout_s: float,
                   decode: Callable[..., Any], zsession: Any = None, key: str | None = None) -> dict | None:
    """Block until a valid ``start`` control message (or stop / timeout).

    With ``zsession`` and ``key``, also ask the launcher for it every 0.25 s:
    the start of a run already going on (the process was restarted).
    """
    deadline = time.monotonic() + timeout_s
    next_ask = time.monotonic()
    while not stop.is_set() and time.monotonic() < deadline:
        if zsession is not None and time.monotonic() >= next_ask:
            zsession.get(key, handler=lambda reply: inbox.put(reply.ok.payload.to_bytes()) if reply.ok is not None else None,
                         timeout=1.0)
            next_ask = time.monotonic() + 0.25
        frame = inbox.get(0.05)
        if frame is None:
            continue
        try:
            env = decode(frame, session=session, kind="ctl")
        except ValueError:
            continue
        body = env.body
        if body.get("cmd") == "start":
            return body
    return None
