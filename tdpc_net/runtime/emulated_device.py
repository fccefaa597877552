"""``tdpc-net device``: the emulated master device, a process of its own behind the device contract.

It implements the device's half of docs/devices.md with the scenario's own
operator and device model (:mod:`tdpc_net.master_plant`): the hand follows the
scenario's command, the handle moves under the hand and the displayed force.  Per
tick of its own grid — 1 kHz, a haptic device's servo rate (the master's ΔT if
shorter, or ``--period``), half a period after the master's ticks, so that the two
never read and write at the same instant — it:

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
import math
import os
import secrets
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from tdpc_net import wire
from tdpc_net.histogram import LogHistogram
from tdpc_net.gc_pause import paused_gc
from tdpc_net.master_plant import master_plant
from tdpc_net.messages import DeviceForce, DeviceState
from tdpc_net.scenario import Scenario

from . import exit_status, liveliness, pacing, runfiles, signals, start_message, transport
from .endpoint import RxCounter

#: the emulated device's period by default: a haptic device's servo rate, 1 kHz (the master's ΔT if shorter)
DEVICE_PERIOD_S = 0.001


def run(scenario: Scenario, args: argparse.Namespace) -> int:
    import zenoh

    keys = transport.Keys(args.session)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    signals.install_stop_handlers(stop)
    stem = runfiles.file_stem("device", args)
    report: dict[str, Any] = {"role": "device", "session": args.session, "pid": os.getpid(),
                              "incarnation": args.incarnation}
    try:
        with zenoh.open(transport.zenoh_config(args)) as zs:
            return _run(scenario, args, zs, keys, stop, report)
    finally:
        runfiles.write_json(out / f"{stem}.json", report)


def _run(scenario: Scenario, args: argparse.Namespace, zs: Any, keys: transport.Keys, stop: threading.Event,
         report: dict[str, Any]) -> int:
    period_s = args.period if args.period is not None else min(scenario.timing.dt_s, DEVICE_PERIOD_S)
    if not period_s > 0.0 or not math.isfinite(period_s):
        raise ValueError(f"--period {period_s!r}: must be a positive number of seconds")
    ctl = transport.Inbox()
    ctl_sub = zs.declare_subscriber(keys.ctl_start, ctl.callback)
    forces = transport.ChannelInbox(zs, keys.device_force)
    pub = transport.publisher(zs, keys.device_state)
    token = zs.liveliness().declare_token(keys.alive("device"))
    launcher = (liveliness.LauncherWatch(zs, keys, stop, report, me="device")
                if args.supervised else None)
    try:
        start = start_message.wait_for_start(ctl, args.session, stop, args.start_timeout, wire.decode,
                                             zs, keys.ctl_start)
        if start is None:
            report["error"] = "no start message" if not stop.is_set() else "stopped before start"
            return exit_status.OK if stop.is_set() else exit_status.NO_PEERS
        device = EmulatedDevice(scenario, period_s, start, pub=pub, session=args.session)
        with paused_gc(collect_first=True):
            device.run(forces, stop)
        report.update(device.summary(), stopped_early=stop.is_set())
        return exit_status.OK
    finally:
        for declared in (token, forces, ctl_sub):
            declared.undeclare()
        if launcher is not None:
            launcher.close()


class EmulatedDevice:
    """The scenario's operator and device on a grid of their own, over the device contract."""

    def __init__(self, scenario: Scenario, period_s: float, start: dict[str, Any], *, pub: Any, session: str):
        self.plant = master_plant(scenario.operator, scenario.master, period_s, scenario.excitation)
        self.period_ns = round(period_s * 1e9)
        self.period_s, self.pub, self.session = period_s, pub, session
        t0, run_ns = int(start["t0_ns"]), int(start["n_ticks"]) * int(start["dt_ns"])
        self.offset_ns = pacing.realtime_offset_ns()
        # half a period after the master's grid, one period past its end (its last tick reads a state)
        first = pacing.join_tick(t0, self.period_ns, time.time_ns())
        self.pacer = pacing.Pacer(t0 - self.offset_ns + self.period_ns // 2, self.period_ns,
                                  run_ns // self.period_ns + 1, first_tick=first)
        self.rx = RxCounter(not_before_ns=t0 - transport.STAMP_SLACK_NS)
        self.src, self.sent = secrets.randbits(32), 0
        self.held: DeviceForce | None = None     # the newest force frame
        self.applied_n = -1                        # the tick of the force displayed since the last reading
        self.safe_ticks = 0
        self.force_age = LogHistogram()

    def run(self, forces: transport.ChannelInbox, stop: threading.Event) -> None:
        """Until the grid's end or a stop."""
        self.pacer.stop = stop
        plant, pacer, period = self.plant, self.pacer, self.period_s
        while (tick := pacer.next()) is not None:
            j, skipped = tick
            for i in skipped:                     # late: the handle moved on under the held force
                plant.sample((i + 0.5) * period)
                plant.advance(self.force_N())
            x, v, _, _, f_h = plant.sample((j + 0.5) * period)
            self.publish(DeviceState(x, v, f_h, self.applied_n))   # the force held over the interval just ended
            self.take(forces.drain())
            f_m = self.force_N()
            self.applied_n = -1 if self.held is None else self.held.n
            plant.advance(f_m)

    def take(self, frames: list[bytes]) -> None:
        """The newest valid force frame becomes the held one."""
        for frame in frames:
            env = self.rx.accept(frame, self.session, "dfc")
            if env is not None and (self.held is None or env.body.n > self.held.n):
                self.held = env.body
                # the force's age when the device takes it: the transport's part of the loop
                self.force_age.add(np.array([time.monotonic_ns() + self.offset_ns - env.stamp_ns], dtype=np.int64))

    def force_N(self) -> float:
        """The force displayed over the coming period: the held frame's, 0 when it says safe."""
        held = self.held
        if held is None or held.safe:
            self.safe_ticks += held is not None
            return 0.0
        return held.f_m_N

    def publish(self, state: DeviceState) -> None:
        stamp = time.monotonic_ns() + self.offset_ns
        self.pub.put(wire.encode("dst", self.session, self.sent, stamp, state, self.src))
        self.sent += 1

    def summary(self) -> dict[str, Any]:
        return {"period_s": self.period_s, "sent": self.sent, "src": self.src, "rx": self.rx.summary(),
                "safe_ticks": self.safe_ticks, "E_m_cont_J": self.plant.E_m_cont_J,
                "final_applied_n": -1 if self.held is None else self.held.n,
                "force_age_us": self.force_age.summary(1e-3),
                "timing": self.pacer.summary(), "usage": runfiles.cpu_usage()}
