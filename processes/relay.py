"""The relay process: the network between master and slave (DESIGN §2.1, §2.3).

It subscribes to ``…/fwd/tx`` and ``…/bwd/tx``, decides each message's fate
with the profile's sampler (:mod:`tdpc_net.profiles`) from the sender's stamp
relative to the grid start, and republishes each copy on ``…/fwd/rx`` or
``…/bwd/rx`` at ``stamp + delay`` (a corrupted copy with one bit flipped).  It
reads only the envelope (kind, session, sequence number, stamp), never the
control data.  Per message it records the delay the profile asked for and the
delay it really applied (publication time − stamp); at the end it writes
``<out>/relay.json`` (counts, delay-error percentiles) and ``<out>/relay.npz``.
"""

from __future__ import annotations

import argparse
import heapq
import os
import queue
import threading
import time
from array import array
from pathlib import Path
from typing import Any

import numpy as np

from tdpc_net import profiles, wire

from . import common

DIRECTIONS = ("fwd", "bwd")


class _Tagged:
    """Zenoh callback: enqueue (direction, bytes); nothing else."""

    def __init__(self, q: queue.SimpleQueue, direction: int):
        self.q, self.direction = q, direction

    def __call__(self, sample: Any) -> None:
        self.q.put((self.direction, sample.payload.to_bytes()))


def run(args: argparse.Namespace) -> int:
    import zenoh

    profile = profiles.load(args.profile)      # a bad profile stops here, before any traffic
    keys = common.Keys(args.session)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    common.install_stop_handlers(stop)
    q: queue.SimpleQueue = queue.SimpleQueue()
    ctl = common.Inbox()
    counts = {d: dict(received=0, invalid=0, dropped=0, duplicated=0, reordered=0, corrupted=0,
                      delivered=0, in_flight_at_end=0) for d in DIRECTIONS}
    log = {d: {k: array("q") for k in ("seq", "stamp_ns", "profile_delay_ns", "applied_delay_ns", "corrupt")}
           for d in DIRECTIONS}
    report: dict[str, Any] = {"role": "relay", "session": args.session, "pid": os.getpid(),
                              "profile": profile.name}
    with zenoh.open(common.zenoh_config(args)) as session:
        subs = [session.declare_subscriber(keys.fwd_tx, _Tagged(q, 0)),
                session.declare_subscriber(keys.bwd_tx, _Tagged(q, 1))]
        ctl_sub = session.declare_subscriber(keys.ctl_start, ctl.callback)
        pubs = [common.publisher(session, keys.fwd_rx), common.publisher(session, keys.bwd_rx)]
        token = session.liveliness().declare_token(keys.alive("relay"))
        start = common.wait_for_start(ctl, args.session, stop, args.start_timeout, wire.decode)
        if start is None:
            report["error"] = "no start message" if not stop.is_set() else "stopped before start"
            common.write_json(out / "relay.json", report)
            return 0 if stop.is_set() else 3
        t0_ns = int(start["t0_ns"])
        end_real_ns = t0_ns + int(start["n_ticks"]) * int(start["dt_ns"])
        offset = common.realtime_offset_ns()
        samplers = [profile.sampler("forward"), profile.sampler("backward")]
        heap: list[tuple[int, int, int, bytes, int, int, int, int]] = []
        order = 0
        spin_ns = 100_000
        while not stop.is_set():
            now_real = time.monotonic_ns() + offset
            if now_real >= end_real_ns:
                break
            # publish everything that is due
            while heap and heap[0][0] <= now_real:
                due, _, d, frame, seq, stamp, pdelay, corrupt = heapq.heappop(heap)
                pubs[d].put(frame)
                applied = time.monotonic_ns() + offset - stamp
                c = counts[DIRECTIONS[d]]
                c["delivered"] += 1
                L = log[DIRECTIONS[d]]
                L["seq"].append(seq)
                L["stamp_ns"].append(stamp)
                L["profile_delay_ns"].append(pdelay)
                L["applied_delay_ns"].append(applied)
                L["corrupt"].append(1 if corrupt else 0)
            # wait for a message or for the next due time, whichever is first
            wait_ns = (heap[0][0] if heap else end_real_ns) - (time.monotonic_ns() + offset)
            if wait_ns > spin_ns:
                try:
                    item = q.get(timeout=(wait_ns - spin_ns) / 1e9)
                except queue.Empty:
                    continue
            else:
                try:
                    item = q.get_nowait()
                except queue.Empty:
                    continue
            d, frame = item
            c = counts[DIRECTIONS[d]]
            try:
                env = wire.decode(frame, session=args.session, kind=DIRECTIONS[d])
            except wire.InvalidMessage:
                c["invalid"] += 1
                continue
            c["received"] += 1
            sampler = samplers[d]
            reordered = sampler.n_reordered
            copies = sampler.sample(env.stamp_ns - t0_ns)
            c["reordered"] += sampler.n_reordered - reordered
            if not copies:
                c["dropped"] += 1
                continue
            if len(copies) > 1:
                c["duplicated"] += len(copies) - 1
            for delay_ns, corrupt in copies:
                out_frame = frame
                if corrupt:
                    out_frame = wire.flip_bit(frame, corrupt)
                    c["corrupted"] += 1
                heapq.heappush(heap, (env.stamp_ns + delay_ns, order, d, out_frame, env.seq,
                                      env.stamp_ns, delay_ns, corrupt))
                order += 1
        for item in heap:
            counts[DIRECTIONS[item[2]]]["in_flight_at_end"] += 1
        # messages still queued at the end were received but never scheduled
        try:
            while True:
                d, _ = q.get_nowait()
                counts[DIRECTIONS[d]]["received"] += 1
                counts[DIRECTIONS[d]]["in_flight_at_end"] += 1
        except queue.Empty:
            pass
        delay_error = {}
        arrays = {}
        for d in DIRECTIONS:
            L = {k: np.frombuffer(v, dtype=np.int64) if len(v) else np.zeros(0, np.int64)
                 for k, v in log[d].items()}
            err_us = np.abs(L["applied_delay_ns"] - L["profile_delay_ns"]) / 1e3
            delay_error[d] = common.percentiles(err_us)
            arrays.update({f"{d}_{k}": v for k, v in L.items()})
        report.update(stopped_early=stop.is_set(), counts=counts, delay_error_us=delay_error)
        np.savez(out / "relay.npz", **arrays)
        common.write_json(out / "relay.json", report)
        token.undeclare()
        for s in subs:
            s.undeclare()
        ctl_sub.undeclare()
    return 0
