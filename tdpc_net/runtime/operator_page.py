"""``tdpc-net operator``: the operator page — a person's command into a run, from a browser (docs/devices.md).

One small server on 127.0.0.1 (``websockets``) serves the page
(``operator_page.html``, shipped in the package) and bridges it to the run: each
sample the page sends over its WebSocket — the handle's position, its velocity and
the page's own stamp of the moment — is validated and put on
``tdpc/<session>/operator/intent``, which the master's hand model follows
(``[operator] excitation = "live"``); what the master publishes on
``…/operator/display`` (the force at the device, both positions, W⁺) goes back to
the page a few times a frame.  The Zenoh callback only keeps the newest display
frame; the asyncio loop does the rest.  The address is printed at start
(``operator page: http://127.0.0.1:PORT/``); it listens on loopback unless told
otherwise (``--http HOST:PORT``).  ``tdpc-net demo --operator web`` starts it as a
process of the run.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import math
import os
import secrets
import threading
import time
from importlib import resources
from pathlib import Path
from typing import Any

from tdpc_net import wire
from tdpc_net.messages import OperatorIntent

from . import exit_status, liveliness, runfiles, signals, start_message, transport

log = logging.getLogger("tdpc_net.operator")

#: how often the page is sent the newest display [s]
PUSH_PERIOD_S = 0.02
#: bounds of a page's sample (what the wire accepts)
X_MAX_M, V_MAX_MPS = wire.X_MAX_M, wire.V_MAX_MPS


class LatestFrame:
    """The newest frame of a key: the Zenoh callback only hands it over."""

    def __init__(self) -> None:
        self.frame: bytes | None = None
        self.count = 0

    def callback(self, sample: Any) -> None:
        self.frame = sample.payload.to_bytes()
        self.count += 1


class OperatorPage:
    """The page's server: HTTP for the page, a WebSocket for its samples and the display."""

    def __init__(self, pub: Any, display: LatestFrame, session: str, *, host: str, port: int):
        self.pub, self.display, self.session, self.host, self.port = pub, display, session, host, port
        self.src, self.put = secrets.randbits(32), 0
        self.received = self.invalid = 0
        self.reasons: dict[str, int] = {}
        self.url: str | None = None
        self.html = resources.files("tdpc_net.runtime").joinpath("operator_page.html").read_text(encoding="utf-8")

    def http(self, connection: Any, request: Any) -> Any:
        """``/``: the page; ``/ws``: the WebSocket (the handshake goes on); anything else: 404."""
        if request.path == "/ws":
            return None
        if request.path not in ("/", "/index.html"):
            return connection.respond(404, "not found\n")
        response = connection.respond(200, self.html)
        del response.headers["Content-Type"]
        response.headers["Content-Type"] = "text/html; charset=utf-8"
        return response

    async def handler(self, ws: Any) -> None:
        await ws.send(json.dumps({"session": self.session}))
        pusher = asyncio.ensure_future(self.push(ws))
        try:
            async for message in ws:
                self.take(message)
        finally:
            pusher.cancel()

    async def push(self, ws: Any) -> None:
        seen = -1
        while True:
            await asyncio.sleep(PUSH_PERIOD_S)
            frame, count = self.display.frame, self.display.count
            if frame is None or count == seen:
                continue
            seen = count
            try:
                d = wire.decode(frame, session=self.session, kind="opd").body
            except wire.InvalidMessage:
                continue
            await ws.send(json.dumps(d._asdict()))

    def take(self, message: Any) -> None:
        """One sample of the page: validated, then put on the intent key with the page's stamp."""
        try:
            s = json.loads(message)
            x, v, stamp = s["x_cmd_m"], s["v_cmd_mps"], s["stamp_ns"]
            ok = (all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in (x, v))
                  and abs(x) <= X_MAX_M and abs(v) <= V_MAX_MPS and type(stamp) is int and stamp >= 0)
        except (ValueError, TypeError, KeyError):
            ok = False
        if not ok:
            self.invalid += 1
            return
        self.received += 1
        body = OperatorIntent(float(x), float(v), stamp)
        self.pub.put(wire.encode("opi", self.session, self.put, time.time_ns(), body, self.src))
        self.put += 1

    async def serve(self, stop: threading.Event, end: RunEnd) -> None:
        """Until ``stop``, or the run's end (and a moment for the page to show it)."""
        from websockets.asyncio.server import serve
        async with serve(self.handler, self.host, self.port, process_request=self.http) as server:
            port = server.sockets[0].getsockname()[1]
            self.url = f"http://{self.host}:{port}/"
            log.info(f"operator page: {self.url}")
            while not stop.is_set() and not end.over():
                await asyncio.sleep(0.1)

    def summary(self) -> dict[str, Any]:
        return {"url": self.url, "samples_received": self.received, "samples_invalid": self.invalid,
                "intents_put": self.put, "displays_received": self.display.count}


class RunEnd:
    """When the run ends, from its start message (waited for on a thread: the page is served meanwhile)."""

    #: after the run's last tick, how long the page stays (its display's last frame)
    GRACE_S = 1.0

    def __init__(self, zs: Any, keys: transport.Keys, stop: threading.Event, timeout_s: float):
        self.end_ns: int | None = None
        self.no_start = False
        inbox = transport.Inbox()
        self._sub = zs.declare_subscriber(keys.ctl_start, inbox.callback)
        self._thread = threading.Thread(target=self._wait, args=(inbox, zs, keys, stop, timeout_s),
                                        name="wait for start", daemon=True)
        self._thread.start()

    def _wait(self, inbox: transport.Inbox, zs: Any, keys: transport.Keys, stop: threading.Event,
              timeout_s: float) -> None:
        start = start_message.wait_for_start(inbox, keys.session, stop, timeout_s, wire.decode, zs, keys.ctl_start)
        if start is None:
            self.no_start = True
        else:
            self.end_ns = int(start["t0_ns"]) + int(start["n_ticks"]) * int(start["dt_ns"])

    def over(self) -> bool:
        return self.no_start or (self.end_ns is not None and time.time_ns() > self.end_ns + self.GRACE_S * 1e9)

    def undeclare(self) -> None:
        self._sub.undeclare()


def parse_http(text: str) -> tuple[str, int]:
    """``HOST:PORT`` of ``--http``; the port 0 picks a free one."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"--http {text!r}: expected HOST:PORT, e.g. 127.0.0.1:8080")
    return host.strip("[]"), int(port)


def run(args: argparse.Namespace) -> int:
    import zenoh

    host, port = parse_http(args.http)
    keys = transport.Keys(args.session)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    signals.install_stop_handlers(stop)
    report: dict[str, Any] = {"role": "operator", "session": args.session, "pid": os.getpid()}
    try:
        with zenoh.open(transport.zenoh_config(args)) as zs:
            display = LatestFrame()
            sub = zs.declare_subscriber(keys.operator_display, display.callback)
            page = OperatorPage(transport.publisher(zs, keys.operator_intent), display, args.session,
                                host=host, port=port)
            token = zs.liveliness().declare_token(keys.alive("operator"))
            launcher = (liveliness.LauncherWatch(zs, keys, stop, report, me="operator")
                        if args.supervised else None)
            end = RunEnd(zs, keys, stop, args.start_timeout)
            try:
                asyncio.run(page.serve(stop, end))
            finally:
                report.update(page.summary(), started=end.end_ns is not None)
                for declared in (token, sub, end):
                    declared.undeclare()
                if launcher is not None:
                    launcher.close()
    finally:
        runfiles.write_json(out / "operator.json", report)
    return exit_status.NO_PEERS if report.get("started") is False and not stop.is_set() else exit_status.OK
