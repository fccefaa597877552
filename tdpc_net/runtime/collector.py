"""The launcher's recording: the children's spools tailed into the run's one Rerun file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from tdpc_net.io import recording, spool
from tdpc_net.scenario import from_dict

from . import runfiles, transport


class LiveFigures:
    """A recorder that keeps only what a progress line shows: run time and the lowest W_true
    so far, as the master knows it (the confirmed energy of ``/master/energy/observer``)."""

    pending = False

    def __init__(self) -> None:
        self.t_s = 0.0
        self.min_W_true_J = 0.0
        #: the oldest master tick taken since :meth:`since` was last asked [s]; None: none
        self.oldest_s: float | None = None
        self._col: int | None = None

    def names(self, path: str, names: Any) -> None:
        if path == "/master/energy/observer":
            self._col = list(names).index("W_true_J")

    def document(self, path: str, text: str) -> None:
        pass

    def queue(self, path: str, values: np.ndarray, **lines: Any) -> None:
        if path == "/master/energy/observer" and self._col is not None and len(values):
            self.min_W_true_J = min(self.min_W_true_J, float(values[:, self._col].min()))
            self.t_s = float(lines["time_ns"][-1]) / 1e9
            first = float(lines["time_ns"][0]) / 1e9
            self.oldest_s = first if self.oldest_s is None else min(self.oldest_s, first)

    def since(self) -> tuple[float, float] | None:
        """(oldest, newest) master tick time taken since the last call [s]; None if nothing came."""
        if self.oldest_s is None:
            return None
        out, self.oldest_s = (self.oldest_s, self.t_s), None
        return out

    def pump(self) -> bool:
        return False


class Collector:
    """The run's one Rerun recording, fed from the children's spools while they run.

    The launcher is not paced, so the Rerun SDK's cost lands here and not in
    the 1 kHz loops.  Everything also goes into a :class:`RecordedBuilder`, from
    which the summary is computed — the same data ``tdpc-net report`` reads
    back from the file.
    """

    def __init__(self, save: Path, session: str, out: Path, viewer_url: str | None, *, name: str | None = None):
        save.parent.mkdir(parents=True, exist_ok=True)
        self.stream = recording.open_stream(session, save=save, grpc_url=viewer_url)
        self.stream.send_blueprint(recording.blueprint())
        self.rerun = recording.Recorder(self.stream)
        if name is not None:                 # a live viewer shows it from the start
            self.rerun.name(name)
        self.built = recording.RecordedBuilder(session)
        self.out = out
        #: per role, the spools of its processes in order (a restarted one writes <role>.K.spool)
        self.readers = {role: [spool.SpoolReader(out / f"{role}.spool")] for role in transport.ROLES}
        self.live = LiveFigures()
        self.tee = recording.Tee(self.rerun, self.built, self.live)
        #: at each poll that took master ticks during the run: (run time, lag of the newest tick taken,
        #: lag of the oldest) [ns] — how far behind the run the recording's stream is
        self.lags_ns: list[tuple[int, int, int]] = []

    def add_incarnation(self, role: str, k: int) -> None:
        self.readers[role].append(spool.SpoolReader(self.out / f"{role}.{k}.spool"))

    def poll(self, *, final: bool = False) -> None:
        """Take what the spools completed since the last call, and send it.

        ``final``: the children have ended, so bytes left over in a spool are an error.
        """
        for readers in self.readers.values():
            for reader in readers:
                spool.replay(reader.read_new(), self.tee)
                if final:
                    reader.finish()
        self.rerun.drain()

    def note_lag(self, run_ns: int) -> None:
        """After a poll sent at run time ``run_ns``: how far behind it the master ticks it took were.

        The launcher's own lag, from a tick's time to its send (docs/recording.md, "Live
        view"): the newest tick taken is ``run_ns − newest`` behind, the oldest ``run_ns −
        oldest``; a viewer adds its own.  The last poll, after the children ended, counts too.
        """
        span = self.live.since()
        if span is not None:
            oldest, newest = span
            self.lags_ns.append((run_ns, run_ns - round(newest * 1e9), run_ns - round(oldest * 1e9)))

    def queue_lag(self, t0_ns: int) -> None:
        """``/run/live/lag``: the lags noted, on the ``time`` and ``wall`` timelines (into the file and the
        summary's source alike)."""
        if self.lags_ns:
            lags = np.array(self.lags_ns, dtype=np.int64)
            self.tee.names(recording.LIVE_LAG, ["newest_lag_s", "oldest_lag_s"])
            self.tee.queue(recording.LIVE_LAG, lags[:, 1:] / 1e9, time_ns=lags[:, 0], wall_ns=t0_ns + lags[:, 0])

    @property
    def errors(self) -> list[str]:
        """Spools that could not be read to their end (what came before is recorded)."""
        return [r.error for readers in self.readers.values() for r in readers if r.error]

    def finish(self, recorded: recording.Recorded, documents: dict[str, str], summary: dict[str, Any], *,
               events: list[tuple[int, str]] = (), t0_ns: int | None = None, scenario_name: str = "paper",
               summary_md: str | None = None) -> str | None:
        """Run documents, the summary, the two-sided streams, the run's name, properties and
        events (``events``: the launcher's, stamped on the realtime clock; ``t0_ns`` the grid
        start); close the file.

        Returns what went wrong closing a sink (the file is written regardless), or None.
        """
        try:
            for key, text in documents.items():
                self.rerun.document(key, text)
            self.rerun.document("/run/summary", runfiles.dumps(summary))
            if summary_md is not None:
                self.rerun.document("/run/summary.md", summary_md, markdown=True)
            sc = from_dict(json.loads(documents["/run/scenario"]))
            recording.name_and_properties(self.rerun, scenario=scenario_name,
                                          profile=json.loads(documents["/run/info"])["profile"],
                                          controller=sc.controller.name, dt_s=sc.timing.dt_s,
                                          duration_s=sc.timing.duration_s, summary=summary)
            if "error" not in summary:
                result = recording.load_result(recorded)
                recording.queue_derived(self.rerun, result)
                recording.queue_round_trip(self.rerun, recorded, result)
                recording.queue_events(self.rerun, result, summary, launcher_events=events, t0_ns=t0_ns)
        finally:
            failed = runfiles.close_recording(self.stream, self.rerun)
        return failed

    def recorded(self) -> recording.Recorded:
        return self.built.build(source="demo")
