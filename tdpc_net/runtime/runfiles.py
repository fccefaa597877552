"""A run's files: the recording spool, the timing log, the JSON reports, resource usage.

Each process writes ``<out>/<role>.spool`` while it runs (:mod:`tdpc_net.io.spool`),
its timing into the recording (:class:`TimingLog`), and ``<out>/<role>.json``
at the end (:func:`write_json`); :func:`dumps` is the JSON of stdout too.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from array import array
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tdpc_net.histogram import LogHistogram
from tdpc_net.io.recorder import Recorder
from tdpc_net.io.json_text import dumps

from .pacing import Pacer

if TYPE_CHECKING:
    from tdpc_net.io.spool import SpoolWriter

log = logging.getLogger("tdpc_net.runtime")


def cpu_usage() -> dict[str, float]:
    """This process's CPU seconds and peak RSS so far."""
    import resource
    r = resource.getrusage(resource.RUSAGE_SELF)
    return {"cpu_user_s": r.ru_utime, "cpu_sys_s": r.ru_stime, "max_rss_mib": r.ru_maxrss / 1024}


def add_recording_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("recording")
    g.add_argument("--recording-id", metavar="ID",
                   help="Rerun recording id shared by every process of the run (default: the session name)")
    g.add_argument("--rrd", metavar="FILE", type=Path,
                   help="after the run, turn the spool into this Rerun recording (default <out>/<role>.rrd)")
    g.add_argument("--no-rrd", action="store_true",
                   help="write the spool <out>/<role>.spool only (the demo launcher records it)")
    g.add_argument("--incarnation", type=int, default=0, metavar="K",
                   help="a process restarted into a running run: its files are <out>/<role>.K.* (K ≥ 1)")
    g.add_argument("--supervised", action="store_true",
                   help="end the run cleanly (report written, spool closed) once the launcher that started "
                        "this process is gone (its liveliness token); the demo starts its processes so")


def file_stem(role: str, args: argparse.Namespace) -> str:
    """``<role>``, or ``<role>.K`` for the K-th restart of that process (``--incarnation``)."""
    k = getattr(args, "incarnation", 0)
    if k < 0:
        raise ValueError(f"--incarnation {k}: must be ≥ 0")
    return role if k == 0 else f"{role}.{k}"


def open_spool(out: Path, stem: str) -> Any:
    """This process's recording spool ``<out>/<stem>.spool`` (see :mod:`tdpc_net.io.spool`)."""
    from tdpc_net.io.spool import SpoolWriter
    return SpoolWriter(out / f"{stem}.spool")


def close_spool(spool: Any, args: argparse.Namespace, role: str, out: Path) -> None:
    """Close the spool; unless ``--no-rrd``, turn it into ``<out>/<stem>.rrd`` (or ``--rrd``)."""
    from tdpc_net.io import rerun_writer
    spool.close()
    if not args.no_rrd:
        error = rerun_writer.spool_to_rrd(spool.path, args.rrd or out / f"{file_stem(role, args)}.rrd",
                                       recording_id=args.recording_id or args.session)
        if error:
            log.error(f"{role}: {error}")


def close_recording(recorder: Recorder, streams: list[tuple[Any, str, float]]) -> list[str]:
    """Send what ``recorder`` has queued, then flush and close each of ``streams`` (stream, the
    sink's name, its bound [s]) within its bound (:func:`tdpc_net.io.rerun_writer.close_stream`).

    A sink that has gone or stalled (a live viewer closed mid-run: "gRPC connection
    severed"; one that stopped reading) does not stop the others, nor the run: what
    went wrong is returned, a line per sink, not raised.
    """
    from tdpc_net.io.rerun_writer import close_stream
    errors = []
    try:
        recorder.drain()
    except RuntimeError as exc:
        errors.append(f"recording: {exc}")
    for stream, sink, timeout_s in streams:
        if (failed := close_stream(stream, sink=sink, timeout_s=timeout_s)) is not None:
            errors.append(failed)
    return errors


#: a spool block write may start only this long before the next deadline (one costs 10–30 µs)
PUMP_MARGIN_NS = 300_000


def pump_until(recorder: SpoolWriter, deadline_ns: int, margin_ns: int = PUMP_MARGIN_NS) -> None:
    """Write queued recording blocks while the next deadline is more than ``margin_ns`` away."""
    while recorder.pending and time.monotonic_ns() < deadline_ns - margin_ns:
        recorder.pump()


class TimingLog:
    """``/timing/<role>``: period error, step and recording time, missed deadlines so far — every
    executed tick, in blocks.

    The recording time (``record_s``) is what writing the spool cost after the
    tick's work; the loop calls :meth:`recorded` with it.
    """

    def __init__(self, recorder: Recorder, role: str, pacer: "Pacer", t0_real_ns: int, block_ticks: int):
        from tdpc_net.io.entities import TIMING_FIELDS
        self.recorder, self.pacer, self.t0_real_ns, self.block = recorder, pacer, t0_real_ns, block_ticks
        self.path = f"/timing/{role}"
        self.record_ns = array("q")       #: per tick not yet recorded
        self.record_hist = LogHistogram()
        recorder.names(self.path, TIMING_FIELDS)

    def recorded(self, ns: int) -> None:
        self.record_ns.append(ns)

    def record_summary_us(self) -> dict[str, float]:
        """p50/p99/max of the per-tick recording time [µs]."""
        self.record_hist.add(np.array(self.record_ns, dtype=np.int64))
        del self.record_ns[:]
        return self.record_hist.summary(1e-3)

    def queue(self, final: bool = False) -> None:
        p = self.pacer
        # ticks whose step and recording times are both known; at the end, a tick that
        # never reached the recording (stopped in its step) records 0
        end = len(p.step_ns) if final else min(len(p.step_ns), len(self.record_ns))
        if end < (1 if final else self.block):
            return
        ticks = np.array(p.tick_n[:end], dtype=np.int64)
        rec = np.zeros(end)
        got = np.array(self.record_ns[:end], dtype=np.int64)     # copies: the arrays shrink below
        rec[:got.size] = got / 1e9
        values = np.column_stack([np.array(p.period_error_ns[:end], dtype=np.float64) / 1e9,
                                  np.array(p.step_ns[:end], dtype=np.float64) / 1e9, rec,
                                  np.array(p.missed_n[:end], dtype=np.float64)])
        time_ns = ticks * p.dt
        self.recorder.queue(self.path, values, tick=ticks, time_ns=time_ns, wall_ns=self.t0_real_ns + time_ns)
        # recorded: only the histograms keep them now
        self.record_hist.add(got)
        del self.record_ns[:got.size]
        p.fold(end)


class CountsLog:
    """``/<role>/network/counts``: the process's message counters (cumulative) once per block, with
    its incarnation and sender identity — what a killed process had sent and received up to its
    last block, for the accounting per incarnation (docs/faults.md, "Accounting across a restart").
    """

    def __init__(self, recorder: Recorder, role: str, link: Any, pacer: "Pacer", t0_real_ns: int, block_ticks: int,
                 incarnation: int):
        from tdpc_net.io.entities import COUNT_FIELDS
        self.recorder, self.link, self.pacer, self.t0_real_ns = recorder, link, pacer, t0_real_ns
        self.block, self.incarnation = block_ticks, incarnation
        self.path = f"/{role}/network/counts"
        self._next = pacer.n              # a row at its first tick: where this incarnation begins
        recorder.names(self.path, COUNT_FIELDS)

    def queue(self, final: bool = False) -> None:
        """A row at the newest tick run, once a block has passed (``final``: always)."""
        tick = self.pacer.n - 1
        if tick < 0 or not final and tick < self._next:
            return
        self._next = tick + self.block
        rx = self.link.rx
        row = [self.incarnation, self.link.src, self.link.sent, rx.received, rx.duplicates, rx.invalid]
        time_ns = np.array([tick * self.pacer.dt])
        self.recorder.queue(self.path, np.array([row], dtype=np.float64), tick=np.array([tick]), time_ns=time_ns,
                            wall_ns=self.t0_real_ns + time_ns)


def write_json(path: Path, obj: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(dumps(obj), encoding="utf-8")
    os.replace(tmp, path)
