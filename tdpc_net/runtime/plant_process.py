"""A plant as a process of its own: the shell and the grid the emulated device and the emulated robot share.

``tdpc-net device`` (:mod:`tdpc_net.runtime.emulated_device`) and ``tdpc-net robot``
(:mod:`tdpc_net.runtime.emulated_robot`) are each one side of a contract of
docs/devices.md: a Zenoh session, the start message waited for, a liveliness token
and the launcher watched (:func:`serve`); then a paced loop on a grid of their own
— 1 kHz (the run's ΔT if shorter), half a period after the run's ticks, one past its
end — that publishes its state and holds the newest command (:class:`PlantGrid`).
"""

from __future__ import annotations

import argparse
import math
import os
import secrets
import threading
import time
from pathlib import Path
from typing import Any, Callable

from tdpc_net import wire
from tdpc_net.gc_pause import paused_gc
from tdpc_net.histogram import LogHistogram

from . import exit_status, liveliness, pacing, runfiles, signals, start_message, transport
from .endpoint import RxCounter

#: a plant process's period by default: a haptic device's or a robot's servo rate, 1 kHz (ΔT if shorter)
PERIOD_S = 0.001


def period_of(args: argparse.Namespace, dt_s: float) -> float:
    """``--period``, else :data:`PERIOD_S` or the run's ΔT if shorter."""
    period_s = args.period if args.period is not None else min(dt_s, PERIOD_S)
    if not period_s > 0.0 or not math.isfinite(period_s):
        raise ValueError(f"--period {period_s!r}: must be a positive number of seconds")
    return period_s


class PlantGrid:
    """The loop's grid, the command it holds and the states it publishes; a subclass runs the plant.

    ``kind_in``/``kind_out`` are the command's and the state's frame kinds; the command
    frames carry ``n`` (newer is larger) and ``safe``.
    """

    kind_in = kind_out = ""

    def __init__(self, period_s: float, start: dict[str, Any], *, pub: Any, session: str):
        self.period_s, self.pub, self.session = period_s, pub, session
        self.period_ns = round(period_s * 1e9)
        t0, run_ns = int(start["t0_ns"]), int(start["n_ticks"]) * int(start["dt_ns"])
        self.offset_ns = pacing.realtime_offset_ns()
        # half a period after the run's grid, one period past its end (its last tick reads a state)
        first = pacing.join_tick(t0, self.period_ns, time.time_ns())
        self.pacer = pacing.Pacer(t0 - self.offset_ns + self.period_ns // 2, self.period_ns,
                                  run_ns // self.period_ns + 1, first_tick=first)
        self.rx = RxCounter(not_before_ns=t0 - transport.STAMP_SLACK_NS)
        self.src, self.sent = secrets.randbits(32), 0
        self.held: Any = None                  # the newest command frame's body
        self.applied_n = -1                    # the command held since the last reading
        self.safe_ticks = 0
        self.command_age = LogHistogram()      # a command's age when the plant takes it

    def take(self, frames: list[bytes]) -> None:
        """The newest valid command becomes the held one."""
        for frame in frames:
            env = self.rx.accept(frame, self.session, self.kind_in)
            if env is not None and (self.held is None or env.body.n > self.held.n):
                self.held = env.body
                self.command_age.add_one(time.monotonic_ns() + self.offset_ns - env.stamp_ns)

    def hold(self, value: Callable[[Any], float]) -> float:
        """The held command's value over the coming period (0 when none yet or ``safe``); it becomes the applied one."""
        held = self.held
        self.applied_n = -1 if held is None else held.n
        if held is None or held.safe:
            self.safe_ticks += held is not None
            return 0.0
        return value(held)

    def publish(self, state: Any) -> None:
        stamp = time.monotonic_ns() + self.offset_ns
        self.pub.put(wire.encode(self.kind_out, self.session, self.sent, stamp, state, self.src))
        self.sent += 1

    def summary(self) -> dict[str, Any]:
        return {"period_s": self.period_s, "sent": self.sent, "src": self.src, "rx": self.rx.summary(),
                "safe_ticks": self.safe_ticks, "final_applied_n": self.applied_n,
                "command_age_us": self.command_age.summary(1e-3),
                "timing": self.pacer.summary(), "usage": runfiles.cpu_usage()}


def serve(role: str, args: argparse.Namespace, keys_of: Callable[[transport.Keys], tuple[str, str]],
          grid: Callable[[dict[str, Any], Any], Any], report: dict[str, Any]) -> int:
    """The process of ``role``: its session and token, the start waited for, ``grid(start, pub).run(inbox, stop)``
    on the command key, its report in ``<out>/<role>.json``.  ``keys_of`` gives (command key, state key)."""
    import zenoh

    keys = transport.Keys(args.session)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    signals.install_stop_handlers(stop)
    report.update(role=role, session=args.session, pid=os.getpid(), incarnation=args.incarnation)
    command_key, state_key = keys_of(keys)
    try:
        with zenoh.open(transport.zenoh_config(args)) as zs:
            ctl = transport.Inbox()
            declared: list[Any] = [zs.declare_subscriber(keys.ctl_start, ctl.callback),
                                   transport.ChannelInbox(zs, command_key),
                        zs.liveliness().declare_token(keys.alive(role))]
            pub = transport.publisher(zs, state_key)
            launcher = liveliness.LauncherWatch(zs, keys, stop, report, me=role) if args.supervised else None
            try:
                start = start_message.wait_for_start(ctl, args.session, stop, args.start_timeout, wire.decode,
                                                     zs, keys.ctl_start)
                if start is None:
                    report["error"] = "no start message" if not stop.is_set() else "stopped before start"
                    return exit_status.OK if stop.is_set() else exit_status.NO_PEERS
                loop = grid(start, pub)
                with paused_gc(collect_first=True):
                    loop.run(declared[1], stop)
                report.update(loop.summary(), stopped_early=stop.is_set())
                return exit_status.OK
            finally:
                for d in declared:
                    d.undeclare()
                if launcher is not None:
                    launcher.close()
    finally:
        runfiles.write_json(out / f"{runfiles.file_stem(role, args)}.json", report)
