"""The relay process: the network between master and slave (docs/design.md §2.1, §2.3).

It subscribes to ``…/fwd/tx`` and ``…/bwd/tx``, decides each message's fate
with the profile's sampler (:mod:`tdpc_net.profiles`) from the sender's stamp
relative to the grid start, and republishes each copy on ``…/fwd/rx`` or
``…/bwd/rx`` at ``stamp + delay`` (a corrupted copy with one bit flipped).  It
reads only the envelope (kind, session, sequence number, stamp), never the
control data.  Per message it records the delay the profile asked for and the
delay it really applied (publication time − stamp) and streams both, in
blocks, into its recording spool ``<out>/relay.spool`` (``/relay/<dir>/delay``, ``…/message``,
cumulative counters ``/relay/<dir>/counts``; :mod:`tdpc_net.io.entities`).  At the
end it adds its report (counts, delay-error percentiles) as ``/relay/report``
and writes it to ``<out>/relay.json``.
"""

from __future__ import annotations

import argparse
import heapq
import os
import threading
import time
from array import array
from pathlib import Path
from typing import Any

import numpy as np

from tdpc_net import profiles, wire

from tdpc_net.io import entities
from tdpc_net.io.recorder import Recorder
from tdpc_net.histogram import LogHistogram
from tdpc_net.gc_pause import paused_gc

from . import exit_status, liveliness, pacing, runfiles, scheduling, signals, start_message, transport

DIRECTIONS = ("fwd", "bwd")

#: how often the relay looks for arrivals when nothing is due sooner: a quarter of the least
#: time to spare an arrival had lately (its due time − when it was taken in), within these
#: bounds — so a message whose delay is shorter than the shortest goes out up to that late
#: (docs/runtime.md, "Where a tick's time goes")
POLL_MIN_NS, POLL_MAX_NS = 250_000, 5_000_000
#: arrivals per window of the least time to spare (the last two windows count)
SLACK_WINDOW = 1024
#: blocks of delivered messages the relay may hold unrecorded: past this it records even
#: when it is never idle (a profile with no time to spare, e.g. zero delay at 1 kHz), at the
#: cost of one block write's delay (10–30 µs) to the message due then
BEHIND_BLOCKS = 2
_LOG_FIELDS = ("seq", "stamp_ns", "profile_delay_ns", "applied_delay_ns", "corrupt")


class Relay:
    """Scheduling and accounting of both directions; Zenoh (``pubs``) and the clock are given."""

    def __init__(self, profile: profiles.Profile, session: str, t0_ns: int, pubs: list, offset_ns: int,
                 recorder: Recorder | None = None, block: int = 100, clock: pacing.MonotonicClock | None = None):
        self.session, self.t0_ns, self.pubs, self.offset_ns = session, t0_ns, pubs, offset_ns
        if clock is None:                  # the real clock: this thread paces the releases
            clock = pacing.MonotonicClock()
            pacing.tight_timer_slack()
        self.clock = clock
        self.recorder, self.block = recorder, block
        if recorder is not None:
            for d in DIRECTIONS:
                recorder.names(f"/relay/{d}/delay", entities.RELAY_DELAY_FIELDS)
                recorder.names(f"/relay/{d}/message", entities.RELAY_MESSAGE_FIELDS)
                recorder.names(f"/relay/{d}/counts", entities.RELAY_COUNT_FIELDS)
        self.samplers = [profile.sampler("forward"), profile.sampler("backward")]
        self.counts = {d: dict(received=0, invalid=0, dropped=0, duplicated=0, reordered=0,
                               out_of_order=0, corrupted=0, delivered=0, in_flight_at_end=0)
                       for d in DIRECTIONS}
        self._max_seq = [-1, -1]
        #: rejected frames by reason (wire.REASONS, "stamped before this run"), per direction
        self.invalid_reasons: dict[str, dict[str, int]] = {d: {} for d in DIRECTIONS}
        self._src: list[int | None] = [None, None]   # a restarted sender's sequence starts afresh
        #: valid messages received per sender identity: what a killed sender had sent, as the relay saw it
        self.received_by_src: dict[str, dict[int, int]] = {d: {} for d in DIRECTIONS}
        self.log = {d: {k: array("q") for k in _LOG_FIELDS} for d in DIRECTIONS}
        #: |applied − profile| [ns] of the messages already recorded (and dropped from ``log``):
        #: all a long run keeps of them, in fixed memory, for the percentiles of its report
        self.delay_error_hist = {d: LogHistogram() for d in DIRECTIONS}
        self.heap: list[tuple] = []
        self._order = 0
        #: (process CPU s, monotonic s) when :meth:`run` began
        self.cpu_start: tuple[float, float] | None = None
        #: least time to spare of the arrivals [ns]: the last window's and this one's
        self._slack_ns: list[int | None] = [None, None]
        self._slack_seen = 0
        #: writing what :meth:`_behind` queued, a block a pass, idle or not
        self._catching_up = False

    def now_real_ns(self) -> int:
        return self.clock.now_ns() + self.offset_ns

    def schedule(self, d: int, frame: bytes) -> None:
        """Validate the envelope and queue each copy the profile lets through."""
        c = self.counts[DIRECTIONS[d]]
        try:
            env = wire.decode(frame, session=self.session, kind=DIRECTIONS[d])
        except wire.InvalidMessage as exc:
            self._reject(d, exc.reason)
            return
        if env.stamp_ns < self.t0_ns - transport.STAMP_SLACK_NS:    # an earlier run's process
            self._reject(d, "stamped before this run")
            return
        c["received"] += 1
        by_src = self.received_by_src[DIRECTIONS[d]]
        by_src[env.src] = by_src.get(env.src, 0) + 1
        if env.src != self._src[d]:
            self._src[d], self._max_seq[d] = env.src, -1
        sampler = self.samplers[d]
        reordered = sampler.n_reordered
        copies = sampler.sample(env.stamp_ns - self.t0_ns)
        if copies:
            self._note_slack(env.stamp_ns + min(c[0] for c in copies) - self.now_real_ns())
        c["reordered"] += sampler.n_reordered - reordered
        if not copies:
            c["dropped"] += 1
            return
        c["duplicated"] += len(copies) - 1
        for delay_ns, corrupt in copies:
            out = wire.flip_bit(frame, corrupt) if corrupt else frame
            heapq.heappush(self.heap, (env.stamp_ns + delay_ns, self._order, d, out, env.seq,
                                       env.stamp_ns, delay_ns, corrupt))
            self._order += 1

    def _note_slack(self, slack_ns: int) -> None:
        """The least time to spare of this window's arrivals; a new window every SLACK_WINDOW."""
        prev, cur = self._slack_ns
        self._slack_ns = [prev, slack_ns if cur is None else min(cur, slack_ns)]
        self._slack_seen += 1
        if self._slack_seen % SLACK_WINDOW == 0:
            self._slack_ns = [self._slack_ns[1], None]

    def _count_left(self, d: int, frame: bytes) -> None:
        """A frame that came after the end: received and in flight, or invalid."""
        try:
            wire.decode(frame, session=self.session, kind=DIRECTIONS[d])
        except wire.InvalidMessage as exc:
            self._reject(d, exc.reason)
            return
        c = self.counts[DIRECTIONS[d]]
        c["received"] += 1
        c["in_flight_at_end"] += 1

    def _reject(self, d: int, reason: str) -> None:
        self.counts[DIRECTIONS[d]]["invalid"] += 1
        r = self.invalid_reasons[DIRECTIONS[d]]
        r[reason] = r.get(reason, 0) + 1

    def publish_due(self) -> None:
        heap = self.heap
        while heap and heap[0][0] <= (now := self.now_real_ns()):
            _, _, d, frame, seq, stamp, pdelay, corrupt = heapq.heappop(heap)
            # released now: handed to the transport, as the sender's stamp is taken before its put
            applied = now - stamp
            self.pubs[d].put(frame)
            c, L = self.counts[DIRECTIONS[d]], self.log[DIRECTIONS[d]]
            c["delivered"] += 1
            if seq < self._max_seq[d]:          # delivered behind a later message (jitter, reorder)
                c["out_of_order"] += 1
            else:
                self._max_seq[d] = seq
            c["corrupted"] += 1 if corrupt else 0
            for k, v in zip(_LOG_FIELDS, (seq, stamp, pdelay, applied, 1 if corrupt else 0)):
                L[k].append(v)

    def queue_log(self, final: bool = False) -> None:
        """Queue the delivered messages' delays (and the counters) on the recorder, in blocks."""
        recorder = self.recorder
        if recorder is None:
            return
        for d in DIRECTIONS:
            L = self.log[d]
            end = len(L["seq"])
            if end < (1 if final else self.block):
                if final:                # the last counters, also when nothing was delivered since
                    self._queue_counts(recorder, d, self.now_real_ns())
                continue
            stamp = np.array(L["stamp_ns"], dtype=np.int64)
            applied = np.array(L["applied_delay_ns"], dtype=np.int64)
            lines = {"time_ns": stamp - self.t0_ns, "wall_ns": stamp + applied}
            delays = np.column_stack([np.array(L["profile_delay_ns"], dtype=np.float64) / 1e9,
                                      applied / 1e9])
            recorder.queue(f"/relay/{d}/delay", delays, **lines)
            ids = np.column_stack([np.array(L["seq"], dtype=np.float64),
                                   np.array(L["corrupt"], dtype=np.float64)])
            recorder.queue(f"/relay/{d}/message", ids, **lines)
            self._queue_counts(recorder, d, self.now_real_ns() if final else int(stamp[-1] + applied[-1]))
            self._forget(d, end)

    def _behind(self) -> bool:
        """More delivered messages held unrecorded than :data:`BEHIND_BLOCKS` blocks, in either direction."""
        return any(len(L["seq"]) >= BEHIND_BLOCKS * self.block for L in self.log.values())

    def _forget(self, d: str, end: int) -> None:
        """Drop the first ``end`` logged messages (recorded), keeping their delay error only."""
        L = self.log[d]
        self.delay_error_hist[d].add(np.abs(np.array(L["applied_delay_ns"][:end], dtype=np.int64)
                                            - np.array(L["profile_delay_ns"][:end], dtype=np.int64)))
        for k in _LOG_FIELDS:
            del L[k][:end]

    def _queue_counts(self, recorder: Recorder, d: str, now_real_ns: int) -> None:
        """One row of the cumulative counters, at ``now`` (``time`` = now − t0)."""
        c = self.counts[d]
        recorder.queue(f"/relay/{d}/counts",
                       np.array([[c[k] for k in entities.RELAY_COUNT_FIELDS]], dtype=np.float64),
                       time_ns=np.array([now_real_ns - self.t0_ns]), wall_ns=np.array([now_real_ns]))

    def poll_ns(self) -> int:
        """How long until the next look for arrivals (:data:`POLL_MIN_NS` … :data:`POLL_MAX_NS`)."""
        known = [v for v in self._slack_ns if v is not None]
        return POLL_MIN_NS if not known else min(max(min(known) // 4, POLL_MIN_NS), POLL_MAX_NS)

    def run(self, inboxes: list, end_real_ns: int, stop: threading.Event,
            spin_ns: int = pacing.SPIN_NS) -> None:
        """Until the grid's end, paced on absolute due times: take what arrived (``inboxes``,
        one per direction), publish what is due, and sleep until the next due time — spinning
        its last ``spin_ns`` — or the next look for arrivals (:meth:`poll_ns`), whichever is first.
        """
        clock, offset = self.clock, self.offset_ns
        self.cpu_start = (time.process_time(), time.monotonic())
        while not stop.is_set():
            # what is due first: the senders tick on one grid, so arrivals come in bursts at the
            # moment earlier ticks' messages fall due, and taking them in costs ~20 µs each
            self.publish_due()
            for d, inbox in enumerate(inboxes):
                for frame in inbox.drain():
                    self.schedule(d, frame)
            self.publish_due()
            now = self.now_real_ns()
            if now >= end_real_ns:
                return
            due = min(self.heap[0][0] if self.heap else end_real_ns, end_real_ns)
            wake = min(due, now + self.poll_ns())
            # idle (nothing due soon), or too far behind to wait for idle time: record
            idle = wake - now > 2 * runfiles.PUMP_MARGIN_NS
            if self.recorder is not None and (idle or self._catching_up or self._behind()):
                self.queue_log()
                more = self.recorder.pump()
                self._catching_up = more and not idle     # behind: a block a pass until written
                if more:
                    continue
            if clock.wait_until(wake - offset, stop, spin_ns if wake == due else 0):
                return

    def finish(self, inboxes: list, drain_s: float) -> dict[str, Any]:
        """Count what is left and summarise.

        Still in flight: the copies not yet due, and whatever the senders' last
        ticks publish until ``drain_s`` after the end (received, never scheduled).
        """
        for item in self.heap:
            self.counts[DIRECTIONS[item[2]]]["in_flight_at_end"] += 1
        deadline = time.monotonic() + drain_s
        while time.monotonic() < deadline:
            for d, inbox in enumerate(inboxes):
                for frame in inbox.drain():
                    self._count_left(d, frame)
            time.sleep(transport.ChannelInbox.POLL_S)
        self.queue_log(final=True)
        delay_error = {}
        for name in DIRECTIONS:
            self._forget(name, len(self.log[name]["seq"]))    # without a recorder, nothing was yet
            delay_error[name] = self.delay_error_hist[name].summary(1e-3)
        return {"counts": self.counts, "invalid_reasons": self.invalid_reasons, "delay_error_us": delay_error,
                "cpu_share": pacing.cpu_share(self.cpu_start)}


def run(args: argparse.Namespace) -> int:
    import zenoh

    profile = profiles.load(args.profile)      # a bad profile stops here, before any traffic
    keys = transport.Keys(args.session)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    signals.install_stop_handlers(stop)
    ctl = transport.Inbox()
    report: dict[str, Any] = {"role": "relay", "session": args.session, "pid": os.getpid(),
                              "profile": profile.name, "tf_s": profile.forward.base_delay_ms(0.0) / 1e3,
                              "tb_s": profile.backward.base_delay_ms(0.0) / 1e3}
    stem = runfiles.file_stem("relay", args)
    rec = runfiles.open_spool(out, stem)
    try:
        with zenoh.open(transport.zenoh_config(args)) as session:
            inboxes = [transport.ChannelInbox(session, keys.fwd_tx), transport.ChannelInbox(session, keys.bwd_tx)]
            subs: list[Any] = [*inboxes, session.declare_subscriber(keys.ctl_start, ctl.callback)]
            pubs = [transport.publisher(session, keys.fwd_rx), transport.publisher(session, keys.bwd_rx)]
            token = session.liveliness().declare_token(keys.alive("relay"))
            launcher = (liveliness.LauncherWatch(session, keys, stop, report, me="relay")
                        if getattr(args, "supervised", False) else None)
            start = start_message.wait_for_start(ctl, args.session, stop, args.start_timeout, wire.decode,
                                          session, keys.ctl_start)
            if start is None:
                report["error"] = "no start message" if not stop.is_set() else "stopped before start"
                return exit_status.OK if stop.is_set() else exit_status.NO_PEERS
            t0_ns = int(start["t0_ns"])
            report["joined_late_s"] = max(time.time_ns() - t0_ns, 0) / 1e9   # > 0: restarted into the run
            relay = Relay(profile, args.session, t0_ns, pubs, pacing.realtime_offset_ns(), rec)
            background = scheduling.background_threads()     # Zenoh's: between releases
            # its releases preempt the endpoints' ticks: real-time under --rt, else a short slice
            report["scheduling"] = (scheduling.realtime_pacing("relay") if args.rt else
                                    {"policy": "other",
                                     "slice_ns": scheduling.RELAY_SLICE_NS if scheduling.short_slice() else None}
                                    ) | {"background_threads_batch": background}
            try:
                with paused_gc(collect_first=True):
                    relay.run(inboxes, t0_ns + int(start["n_ticks"]) * int(start["dt_ns"]), stop)
            finally:
                result = relay.finish(inboxes, args.drain_s)
                report.update(stopped_early=stop.is_set(), counts=result["counts"],
                              usage={**runfiles.cpu_usage(), "loop_cpu_share": result["cpu_share"]},
                              invalid_reasons=result["invalid_reasons"],
                              t0_ns=t0_ns, playout_ticks=int(start["playout_ticks"]),
                              delay_error_us=result["delay_error_us"],
                              received_by_src={d: {str(s): n for s, n in by.items()}
                                               for d, by in relay.received_by_src.items()})
            token.undeclare()
            if launcher is not None:
                launcher.close()
            for s in subs:
                s.undeclare()
    finally:
        runfiles.write_json(out / f"{stem}.json", report)
        rec.document("/relay/report", runfiles.dumps(report))
        runfiles.close_spool(rec, args, "relay", out)
    return exit_status.OK
