"""The launcher's recording: the children's spools tailed into the run's one Rerun file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from tdpc_net.analysis.report import realtime_summary
from tdpc_net.analysis.run_summary import RunSummary
from tdpc_net.analysis.verdict import verdict_text
from tdpc_net.io import entities, rerun_writer, spool
from tdpc_net.io.recorder import NullRecorder
from tdpc_net.scenario import Scenario, from_dict

from . import runfiles, transport


class LiveFigures(NullRecorder):
    """A recorder that keeps only what a progress line shows: run time and the lowest W_true
    so far, as the master knows it (the confirmed energy of ``/master/energy/observer``)."""

    def __init__(self) -> None:
        self.t_s = 0.0
        self.min_W_true_J = 0.0
        #: the oldest master tick taken since :meth:`since` was last asked [s]; None: none
        self.oldest_s: float | None = None
        self._col: int | None = None

    def names(self, path: str, names: Iterable[str]) -> None:
        if path == "/master/energy/observer":
            self._col = list(names).index("W_true_J")

    def queue(self, path: str, values: np.ndarray, *, tick: np.ndarray | None = None,
              slot: np.ndarray | None = None, time_ns: np.ndarray | None = None,
              wall_ns: np.ndarray | None = None) -> None:
        if path == "/master/energy/observer" and self._col is not None and len(values) and time_ns is not None:
            self.min_W_true_J = min(self.min_W_true_J, float(values[:, self._col].min()))
            self.t_s = float(time_ns[-1]) / 1e9
            first = float(time_ns[0]) / 1e9
            self.oldest_s = first if self.oldest_s is None else min(self.oldest_s, first)

    def since(self) -> tuple[float, float] | None:
        """(oldest, newest) master tick time taken since the last call [s]; None if nothing came."""
        if self.oldest_s is None:
            return None
        out, self.oldest_s = (self.oldest_s, self.t_s), None
        return out


class RunRecording:
    """A real-time run's one Rerun recording, written as its records come, and its summary.

    Every block goes to the file's Rerun stream (``save``), to a live viewer's at
    ``viewer_url`` if any (a stream of its own, so that a viewer that stalls never
    holds the file back) and into a :class:`RunSummary`, which computes the
    summary as the records come — the same data ``tdpc-net report`` reads back from
    the file — and sends the streams that need both sides; nothing is kept per tick
    (docs/runtime.md, "Memory").  :meth:`finish` adds the run's documents, summary,
    name, properties and events and closes the file.
    """

    def __init__(self, save: Path, recording_id: str, viewer_url: str | None, *, scenario: Scenario,
                 playout_ticks: int, profile: str | None, present: set[str] | None = None):
        save.parent.mkdir(parents=True, exist_ok=True)
        self.save, self.recording_id = save, recording_id
        #: (stream, the sink's name, how long closing it may wait)
        self.streams = [(rerun_writer.open_stream(recording_id, save=save), str(save),
                         rerun_writer.FILE_FLUSH_TIMEOUT_S)]
        if viewer_url is not None:
            self.streams.append((rerun_writer.open_stream(recording_id, grpc_url=viewer_url),
                                 f"viewer {viewer_url}", rerun_writer.VIEWER_FLUSH_TIMEOUT_S))
        for stream, _, _ in self.streams:
            stream.send_blueprint(rerun_writer.blueprint())
        recorders = [rerun_writer.RerunRecorder(stream) for stream, _, _ in self.streams]
        #: the file's and the viewer's recorders as one
        self.rerun = recorders[0] if len(recorders) == 1 else rerun_writer.Tee(*recorders)
        # named from the start, so that a live viewer shows it
        self.rerun.name(rerun_writer.run_name(profile=profile, controller=scenario.controller.name,
                                              dt_s=scenario.timing.dt_s))
        self.summary = RunSummary(scenario, playout_ticks=playout_ticks, out=self.rerun, present=present)
        self.tee = rerun_writer.Tee(self.rerun, self.summary)
        self.t0_ns: int | None = None
        #: what went wrong closing a sink (:meth:`finish`), a line each
        self.close_errors: list[str] = []

    def started(self, t0_ns: int) -> None:
        """The grid start on the realtime clock: the ``wall`` timeline of what is derived here."""
        self.t0_ns = t0_ns
        self.summary.started(t0_ns)

    def summarize(self, documents: dict[str, str]) -> dict[str, Any]:
        """The run's summary (:func:`tdpc_net.analysis.report.realtime_summary`), once the records are
        in (``summary.finish()``): ``documents`` (the run's) beside those the processes wrote."""
        return realtime_summary({**self.summary.documents, **documents}, self.summary,
                                recording_id=self.recording_id)

    def finish(self, documents: dict[str, str], summary: dict[str, Any], *,
               events: Iterable[tuple[int, str]] = (), scenario_name: str = "paper",
               summary_md: str | None = None) -> dict[str, Any]:
        """Run documents, the summary, the run's name, properties and events (``events``: the
        launcher's, stamped on the realtime clock); close the file.

        Returns the summary as the command prints it: with ``recording``, and with what went
        wrong closing a sink among its events (the file is written regardless; e.g. a live
        viewer closed mid-run, or one that stopped reading: each sink's close is bounded).
        """
        try:
            for key, text in documents.items():
                self.rerun.document(key, text)
            self.rerun.document("/run/summary", runfiles.dumps(summary))
            if summary_md is not None:
                self.rerun.document("/run/summary.md", summary_md, markdown=True)
            sc = from_dict(json.loads(documents["/run/scenario"]))
            verdict = verdict_text(summary)
            rerun_writer.name_and_properties(self.rerun, scenario=scenario_name,
                                             profile=json.loads(documents["/run/info"])["profile"],
                                             controller=sc.controller.name, dt_s=sc.timing.dt_s,
                                             duration_s=sc.timing.duration_s, verdict=verdict,
                                             plant=rerun_writer.plant_properties(sc.slave))
            rerun_writer.queue_run_events(self.rerun, verdict, end_ns=sc.n_ticks * sc.dt_ns,
                                          launcher_events=events, t0_ns=self.t0_ns)
            self.rerun.drain()
        finally:
            self.close_errors = runfiles.close_recording(self.rerun, self.streams)
        if self.close_errors:
            summary.setdefault("events", []).extend(self.close_errors)
        summary["recording"] = str(self.save)
        return summary


class Collector(RunRecording):
    """The :class:`RunRecording` of a demo, fed from its children's spools while they run.

    The launcher is not paced, so the Rerun SDK's cost lands here and not in
    the 1 kHz loops.
    """

    def __init__(self, save: Path, session: str, out: Path, viewer_url: str | None, *,
                 scenario: Scenario, playout_ticks: int, profile: str | None):
        super().__init__(save, session, viewer_url, scenario=scenario, playout_ticks=playout_ticks, profile=profile)
        self.out = out
        #: per role, the spools of its processes in order (a restarted one writes <role>.K.spool)
        self.readers = {role: [spool.SpoolReader(out / f"{role}.spool")] for role in transport.ROLES}
        self.live = LiveFigures()
        self.tee = rerun_writer.Tee(self.rerun, self.summary, self.live)

    def add_incarnation(self, role: str, k: int) -> None:
        """A restarted process's spool, ``<role>.K.spool`` (a device writes none: its report only)."""
        if role in self.readers:
            self.readers[role].append(spool.SpoolReader(self.out / f"{role}.{k}.spool"))

    def poll(self, *, final: bool = False, max_bytes: int = -1) -> int:
        """Take what the spools completed since the last call (at most ``max_bytes`` of each), and
        send it; returns the frames taken.

        ``final``: the children have ended, so bytes left over in a spool are an error, and
        the summary's joins resolve with what came.
        """
        taken = 0
        for readers in self.readers.values():
            for reader in readers:
                frames = reader.read_new(max_bytes)
                taken += len(frames)
                spool.replay(frames, self.tee)
                if final:
                    reader.finish()
        if final:
            self.summary.finish()
        self.rerun.drain()
        return taken

    def note_lag(self, run_ns: int) -> None:
        """After a poll sent at run time ``run_ns``: how far behind it the master ticks it took were,
        on ``/run/live/lag`` (the ``time`` and ``wall`` timelines; into the file and the summary alike).

        The launcher's own lag, from a tick's time to its send (docs/recording.md, "Live
        view"): the newest tick taken is ``run_ns − newest`` behind, the oldest ``run_ns −
        oldest``; a viewer adds its own.  The last poll, after the children ended, counts too.
        """
        span = self.live.since()
        if span is None or self.t0_ns is None:
            return
        oldest, newest = span
        self.tee.names(entities.LIVE_LAG, ["newest_lag_s", "oldest_lag_s"])
        lags = np.array([[run_ns / 1e9 - newest, run_ns / 1e9 - oldest]])
        self.tee.queue(entities.LIVE_LAG, lags, time_ns=np.array([run_ns]), wall_ns=np.array([self.t0_ns + run_ns]))
        self.rerun.drain()

    @property
    def errors(self) -> list[str]:
        """Spools that could not be read to their end (what came before is recorded)."""
        return [r.error for readers in self.readers.values() for r in readers if r.error]
