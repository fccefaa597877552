"""Writing a run's Rerun recording: column blocks on a stream, tick tables, the blueprint, the run's name,
properties and events, and a process's spool turned into a ``.rrd``.

The recorders share one interface (:class:`tdpc_net.io.recorder.Recorder`):
:class:`RerunRecorder` (the Rerun SDK), the loops' spool
(:class:`tdpc_net.io.spool.SpoolWriter`), :class:`tdpc_net.io.readback.RecordedBuilder`
(in memory) and what the launcher and the analysis tee in.  Nothing here reads
a clock: block writes are paced by the caller (``pump`` after each tick's work).
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np

from .entities import (APPLICATION_ID, EVENTS, FIELDS, GROUPS, LIVE_LAG, ROBOT_STATE, RUN_PROPERTIES, TICK_FIELD,
                       series_colors)
from .recorder import Recorder, RunRecorder

if TYPE_CHECKING:
    from tdpc_net.scenario import SlaveConfig


class RerunRecorder:
    """Column blocks for one ``rerun.RecordingStream``, sent one block per :meth:`pump`.

    Used where nothing is paced (the launcher, offline runs, spool conversion):
    a ``send_columns`` from a 1 kHz loop costs too much of a tick (docs/runtime.md,
    "Performance"), which is why the loops write :mod:`tdpc_net.io.spool` instead.
    """

    def __init__(self, stream: Any):
        import rerun as rr

        self.rr = rr
        self.stream = stream
        self.pending: deque[tuple] = deque()
        self.n_blocks = 0
        self.n_rows = 0
        self._named: set[str] = set()

    def names(self, path: str, names: Iterable[str]) -> None:
        """The series names of an entity (static, once), with the colours of its side."""
        if path not in self._named:
            names = list(names)
            self.stream.log(path, self.rr.SeriesLines(names=names, colors=series_colors(path, len(names))),
                            static=True)
            self._named.add(path)

    def document(self, path: str, text: str, *, markdown: bool = False) -> None:
        """A static text (JSON of a scenario, a report, a summary; Markdown with ``markdown``)."""
        kind = self.rr.MediaType.MARKDOWN if markdown else self.rr.MediaType.TEXT
        self.stream.log(path, self.rr.TextDocument(text, media_type=kind), static=True)

    def name(self, text: str) -> None:
        """The recording's name, which the viewer shows (:func:`run_name`)."""
        self.stream.send_recording_name(text)

    def properties(self, name: str, values: dict[str, Any]) -> None:
        """Recording properties under ``name`` (strings and numbers), shown by the viewer."""
        self.stream.send_property(name, self.rr.AnyValues(**values))

    def event(self, text: str, *, level: str, time_ns: int, wall_ns: int | None = None) -> None:
        """One ``TextLog`` on ``/run/events`` at a point of the ``time`` (and ``wall``) timeline."""
        rr, stream = self.rr, self.stream
        stream.set_time("time", duration=np.timedelta64(int(time_ns), "ns"))
        if wall_ns is not None:
            stream.set_time("wall", timestamp=np.datetime64(int(wall_ns), "ns"))
        stream.log(EVENTS, rr.TextLog(text, level=level))
        stream.reset_time()

    def queue(self, path: str, values: np.ndarray, *, tick: np.ndarray | None = None,
              slot: np.ndarray | None = None, time_ns: np.ndarray | None = None,
              wall_ns: np.ndarray | None = None) -> None:
        """Queue one block: ``values`` (rows × series) with its timelines."""
        if len(values):
            self.pending.append((path, values, tick, slot, time_ns, wall_ns))

    def _send(self, path: str, values: np.ndarray, tick, slot, time_ns, wall_ns) -> None:
        rr = self.rr
        idx = []
        if tick is not None:
            idx.append(rr.TimeColumn("tick", sequence=tick))
        if slot is not None:
            idx.append(rr.TimeColumn("slot", sequence=slot))
        if time_ns is not None:
            idx.append(rr.TimeColumn("time", duration=np.asarray(time_ns, dtype="timedelta64[ns]")))
        if wall_ns is not None:
            idx.append(rr.TimeColumn("wall", timestamp=np.asarray(wall_ns, dtype="datetime64[ns]")))
        self.stream.send_columns(path, indexes=idx,
                                 columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))
        self.n_blocks += 1
        self.n_rows += len(values)

    def pump(self) -> bool:
        """Send one queued block; False when nothing was queued."""
        if not self.pending:
            return False
        self._send(*self.pending.popleft())
        return True

    def drain(self) -> None:
        while self.pump():
            pass


class TickTable:
    """Per-tick records of one side, queued on a recorder in blocks of ``block_ticks``.

    Parameters
    ----------
    recorder : where the blocks go.
    role : ``"master"`` or ``"slave"``.
    dt_ns : ΔT (for the ``time`` timeline).
    block_ticks : rows per block.
    t0_ns : grid start on the realtime clock; gives the ``wall`` timeline (real-time runs).
    """

    def __init__(self, recorder: Recorder, role: str, dt_ns: int, block_ticks: int, t0_ns: int | None = None):
        if role not in GROUPS:
            raise ValueError(f"role {role!r}: expected one of {', '.join(GROUPS)}")
        if block_ticks < 1:
            raise ValueError(f"block_ticks {block_ticks}: need at least 1")
        self.recorder, self.role, self.dt_ns, self.t0_ns = recorder, role, dt_ns, t0_ns
        self.block_ticks = block_ticks
        fields = FIELDS[role]
        #: the block being filled, one record per tick: a tick pays a list append, the block's
        #: conversion into a table (~1 µs a row) is paid when it is queued, in the loop's idle time
        self._rows: list[tuple] = []
        self._width = len(fields)
        self._tick_i = fields.index(TICK_FIELD[role])
        self._slot_i = fields.index("n")
        self._cols = [[fields.index(f) for f in g.fields] for g in GROUPS[role]]
        for g in GROUPS[role]:
            recorder.names(g.path, g.fields)

    @property
    def held(self) -> int:
        """Rows held, not yet queued."""
        return len(self._rows)

    def append(self, record: tuple) -> None:
        """Hold one tick's record; a full block is queued first, so that nothing is lost
        when the loop had no idle time to :meth:`poll` for a while."""
        if len(self._rows) == self.block_ticks:
            self.flush()
        self._rows.append(record)

    def poll(self) -> None:
        """Queue the block once it is full (called in the loop's idle time)."""
        if len(self._rows) == self.block_ticks:
            self.flush()

    def flush(self) -> None:
        """Queue every row held (at a block boundary, and at the end of the run)."""
        if self._rows:
            table = np.array(self._rows, dtype=np.float64).reshape(len(self._rows), self._width)
            self._rows = []
            self.queue_table(table)

    def queue_table(self, table: np.ndarray) -> None:
        """Queue a whole table of records (rows × fields), e.g. an offline run's."""
        tick = table[:, self._tick_i].astype(np.int64)
        slot = table[:, self._slot_i].astype(np.int64)
        time_ns = tick * self.dt_ns
        wall = None if self.t0_ns is None else self.t0_ns + time_ns
        for g, cols in zip(GROUPS[self.role], self._cols):
            self.recorder.queue(g.path, table[:, cols], tick=tick, slot=slot, time_ns=time_ns, wall_ns=wall)


#: how long closing a file's stream may wait for its last blocks and its footer [s]
FILE_FLUSH_TIMEOUT_S = 60.0
#: how long closing a viewer's stream may wait for the viewer to take what is left [s]
VIEWER_FLUSH_TIMEOUT_S = 5.0


def open_stream(recording_id: str, *, save: str | Path | None = None, grpc_url: str | None = None) -> Any:
    """A recording stream of the shared application id, to a file and/or a viewer.

    A run that records to a file and shows a viewer opens a stream for each
    (:class:`tdpc_net.runtime.collector.RunRecording`): a stream waits for its
    slowest sink, and a viewer can stall where a file does not.
    """
    import rerun as rr

    stream = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    sinks: list[Any] = []
    if save is not None:
        sinks.append(rr.FileSink(str(save)))
    if grpc_url is not None:
        sinks.append(rr.GrpcSink(grpc_url))
    if sinks:
        stream.set_sinks(*sinks)
    return stream


#: the streams :func:`close_stream` left behind, held until the process exits: dropping one
#: (``RecordingStream.__del__``, also at the interpreter's exit) would wait for its sink as
#: ``disconnect`` does, so a process that left one behind ends with ``os._exit``
_LEFT_BEHIND: list[Any] = []


def left_behind() -> bool:
    """Whether :func:`close_stream` left a stream behind in this process (see :data:`_LEFT_BEHIND`)."""
    return bool(_LEFT_BEHIND)


def close_stream(stream: Any, *, sink: str, timeout_s: float) -> str | None:
    """Flush ``stream`` within ``timeout_s`` and close it; what went wrong, naming ``sink``, or None.

    A sink that does not take its data in time (a viewer that went away, or
    accepts and never reads) is left behind: its stream is neither disconnected
    nor dropped — Rerun's ``disconnect`` and the stream's finaliser would wait
    for it without a bound — and Rerun's exit handler, which would wait for it
    too, is unregistered; the process then ends without finalising
    (:func:`left_behind`, ``tdpc-net demo``).  Every file has its own stream,
    closed here, so nothing else needs either.
    """
    import rerun as rr

    try:
        stream.flush(timeout_sec=timeout_s)
    except RuntimeError as exc:
        rr.unregister_shutdown()
        _LEFT_BEHIND.append(stream)
        return f"{sink}: {exc} (waited {timeout_s:g} s; left behind)"
    stream.disconnect()
    return None


def blueprint() -> Any:
    """The default layout: the paper's Fig. 6 (a)–(f), then network, controller, tdpn/wave and timing tabs."""
    import rerun.blueprint as rrb

    def ts(name: str, *contents: str) -> Any:
        return rrb.TimeSeriesView(name=name, origin="/", contents=list(contents))

    fig6 = rrb.Grid(
        ts("(a) velocities [m/s]", "/master/velocity", "/slave/velocity"),
        ts("(b) continuous energies [J]", "/master/energy/continuous", "/slave/energy/continuous",
           "/run/energy/continuous_net"),
        ts("(c) discrete energies [J]", "/master/energy/observer", "/run/energy/W_true"),
        ts("(d) f_PC [N]", "/master/pc/f_pc"),
        ts("(e) v_PC [m/s]", "/master/pc/v_pc", "/slave/tdpn/v_pc"),
        ts("(f) predicted vs measured f_s [N]", "/master/force/predicted", "/slave/force"),
        grid_columns=2, name="Fig. 6")
    network = rrb.Grid(
        ts("profile and applied delay [s]", "/relay/fwd/delay", "/relay/bwd/delay"),
        ts("relay counters (cumulative)", "/relay/fwd/counts", "/relay/bwd/counts"),
        ts("late at the slave (1: previous command held)", "/slave/playout/late"),
        ts("master horizon k [ticks]", "/master/network/horizon"),
        ts("round trip: the master's estimate k·ΔT vs the relay's applied delays [s]",
           "/run/network/round_trip"),
        ts("safe state (1: a peer is gone)", "/master/network/safe", "/slave/network/safe"),
        grid_columns=2, name="network")
    controller = rrb.Grid(
        ts("Table I case (0 none, −1 W < 0 unmatched) and flags", "/master/pc/case"),
        ts("α_m [N·s/m], α_s [m/(N·s)]", "/master/pc/alpha", "/slave/tdpn/alpha"),
        ts("W left by the Table I row alone [J]", "/master/energy/table1"),
        ts("estimator θ against the true model's θ (dashed: θ_true)", "/master/estimator/theta",
           "/run/estimator/theta_true"),
        grid_columns=2, name="controller")
    env = rrb.Grid(
        ts("true f_s (the environment) vs measured f_s (the sensor) [N]", "/slave/environment/force",
           "/slave/force"),
        ts("contact (1: touching)", "/slave/environment/contact"),
        ts("positions slot by slot: x_m, x_s and the encoder's x_s [m]", "/run/environment/position"),
        ts("the arm's true v_s vs the encoder's differenced v_s [m/s]", "/slave/velocity", "/slave/sensor/velocity"),
        ts("stiffness K [N/m]", "/slave/environment/stiffness"),
        ts("estimator θ against θ_true", "/master/estimator/theta", "/run/estimator/theta_true"),
        ts("‖θ − θ_true‖ / ‖θ_true‖", "/run/estimator/theta_error"),
        ts("a robot process's states as it reported them (docs/devices.md)", ROBOT_STATE),
        grid_columns=2, name="environment")
    exchange = rrb.Grid(
        ts("TDPN energies at the master [J]", "/master/tdpn/energy", "/master/energy/observer"),
        ts("TDPN energies at the slave [J]", "/slave/tdpn/energy"),
        ts("the slave's own correction (tdpn): v_PC [m/s]", "/slave/tdpn/v_pc"),
        ts("wave variables u, v [√W] (wave)", "/master/wave", "/slave/wave"),
        grid_columns=2, name="tdpn / wave")
    timing = rrb.Vertical(ts("period error, step and recording time [s]; missed deadlines so far",
                             "/timing/**"),
                          ts("how far the recording's stream was behind the run [s]", LIVE_LAG), name="timing")
    return rrb.Blueprint(rrb.Tabs(fig6, network, controller, env, exchange, timing), rrb.TimePanel(timeline="time"),
                         collapse_panels=False)


def run_name(*, profile: str | None, controller: str, dt_s: float) -> str:
    """What the viewer calls a run: ``<profile> · <controller> · <ΔT>`` (constant delays: ``constant``)."""
    return f"{profile or 'constant'} · {controller} · {dt_s * 1e3:g} ms"


def plant_properties(slave: SlaveConfig) -> dict[str, str]:
    """What is at the slave, for the ``run`` properties: ``slave_plant`` (model, mujoco), ``slave_robot``
    (model: stepped by the slave process; external: a robot process) and, for MuJoCo, the model's
    file name (``mujoco_model``)."""
    out = {"slave_plant": slave.plant, "slave_robot": slave.robot}
    if slave.plant == "mujoco" and slave.mujoco_model is not None:
        from tdpc_net.mujoco_plant import model_path           # the path only: MuJoCo is not imported
        out["mujoco_model"] = model_path(slave.mujoco_model).name
    return out


def name_and_properties(recorder: RunRecorder, *, scenario: str, profile: str | None, controller: str,
                        dt_s: float, duration_s: float, verdict: str, plant: dict[str, str]) -> None:
    """The recording's name and its ``run`` properties: scenario, profile, controller, ΔT, the verdict's
    text (:func:`tdpc_net.analysis.verdict.verdict_text`), what is at the slave (``plant``:
    :func:`plant_properties`)."""
    recorder.name(run_name(profile=profile, controller=controller, dt_s=dt_s))
    recorder.properties(RUN_PROPERTIES, {"scenario": scenario, "profile": profile or "constant",
                                         "controller": controller, "dt_s": dt_s, "duration_s": duration_s,
                                         "verdict": verdict, **plant})


#: an event's level by how its text begins (the launcher's events, docs/faults.md)
_LEVELS = (("fault:", "WARN"), ("the run ends", "ERROR"), ("stopping", "WARN"), ("watchdog", "ERROR"))


def queue_run_events(recorder: RunRecorder, verdict: str, *, end_ns: int,
                     launcher_events: Iterable[tuple[int, str]] = (), t0_ns: int | None = None) -> None:
    """The launcher's events (stamped on its realtime clock) and the verdict's failures (``verdict``,
    :func:`tdpc_net.analysis.verdict.verdict_text`; at the run's end, ``end_ns`` on the ``time``
    timeline) on ``/run/events``; each side's safe-state entries and exits are already there
    (:class:`tdpc_net.analysis.run_summary.RunSummary`).  ``t0_ns``: the grid start on the realtime
    clock (real-time runs)."""
    for wall_ns, text in launcher_events:
        level = next((lv for prefix, lv in _LEVELS if text.startswith(prefix)), "INFO")
        time_ns = max(wall_ns - t0_ns, 0) if t0_ns is not None else 0
        recorder.event(text, level=level, time_ns=time_ns, wall_ns=wall_ns if t0_ns is not None else None)
    if verdict.startswith(("not", "error")) or "not accounted" in verdict:
        recorder.event(f"verdict: {verdict}", level="ERROR", time_ns=end_ns,
                       wall_ns=None if t0_ns is None else t0_ns + end_ns)


#: how much of a spool :func:`spool_to_rrd` takes at a time (~20 s of a 1 kHz master's blocks)
SPOOL_PASS_BYTES = 8 << 20


def spool_to_rrd(spool_path: str | Path, rrd_path: str | Path, *, recording_id: str) -> str | None:
    """Turn a process's spool (:mod:`tdpc_net.io.spool`) into a ``.rrd`` of the shared recording id.

    Returns why the spool could not be read to its end (what came before is
    in the file), or None.
    """
    from .spool import SpoolReader, replay

    stream = open_stream(recording_id, save=rrd_path)
    rec = RerunRecorder(stream)
    reader = SpoolReader(spool_path)
    try:
        stream.send_blueprint(blueprint())
        # in parts: an hour's spool is not read into memory, and its chunks interleave in time
        # (what ``tdpc-net merge`` needs to merge the files of a run in bounded memory)
        while frames := reader.read_new(SPOOL_PASS_BYTES):
            replay(frames, rec)
            rec.drain()
        reader.finish()
        rec.drain()
    finally:
        failed = close_stream(stream, sink=str(rrd_path), timeout_s=FILE_FLUSH_TIMEOUT_S)
    return reader.error or failed


class Tee:
    """Several recorders as one (e.g. the Rerun stream and a :class:`tdpc_net.io.readback.RecordedBuilder`)."""

    def __init__(self, *recorders: RunRecorder):
        self.recorders = recorders

    def names(self, path: str, names: Iterable[str]) -> None:
        names = list(names)
        for r in self.recorders:
            r.names(path, names)

    def document(self, path: str, text: str, *, markdown: bool = False) -> None:
        for r in self.recorders:
            r.document(path, text, markdown=markdown)

    def queue(self, path: str, values: np.ndarray, *, tick: np.ndarray | None = None,
              slot: np.ndarray | None = None, time_ns: np.ndarray | None = None,
              wall_ns: np.ndarray | None = None) -> None:
        for r in self.recorders:
            r.queue(path, values, tick=tick, slot=slot, time_ns=time_ns, wall_ns=wall_ns)

    def name(self, text: str) -> None:
        for r in self.recorders:
            r.name(text)

    def properties(self, name: str, values: dict[str, Any]) -> None:
        for r in self.recorders:
            r.properties(name, values)

    def event(self, text: str, *, level: str, time_ns: int, wall_ns: int | None = None) -> None:
        for r in self.recorders:
            r.event(text, level=level, time_ns=time_ns, wall_ns=wall_ns)

    def pump(self) -> bool:
        return any([r.pump() for r in self.recorders])

    def drain(self) -> None:
        for r in self.recorders:
            r.drain()
