"""One run, one Rerun recording: entity layout, column blocks, blueprint, read-back.

docs/design.md §2.4 lists what a recording holds; ``docs/recording.md`` is the layout
for users.  Every per-tick record field of :class:`tdpc_net.master.MasterTick`
and :class:`tdpc_net.slave.SlaveTick` goes into exactly one entity (a group of
related series: a multi-column ``Scalars`` with the field names, units
included, as ``SeriesLines`` names), so that a recording can be read back into
the same columns the run produced (:func:`read`) and the metrics recomputed
from it.  Timelines:

* ``tick`` — the process's own tick index (master n, slave m);
* ``slot`` — the packet index (master n, slave n = m − D), to compare the two
  sides packet by packet (Fig. 6 f);
* ``time`` — scenario time tick·ΔT;
* ``wall`` — real-time runs only: the tick's deadline on the realtime clock.

Three writers share one interface (``names``, ``document``, ``queue``,
``pump``, ``drain``): :class:`Recorder` (the Rerun SDK), the loops' spool
(:class:`tdpc_net.io.spool.SpoolWriter`) and :class:`RecordedBuilder` (in memory,
what :func:`read` returns).  Nothing here reads a clock: block writes are paced
by the caller (``pump`` after each tick's work).
"""

from __future__ import annotations

import json
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from ..columns import RelayMessage, typed_columns
from ..master import MASTER_FIELDS
from ..metrics import energies_below
from ..slave import SLAVE_FIELDS

APPLICATION_ID = "tdpc-net"


@dataclass(frozen=True)
class Group:
    """One entity: a set of record fields logged together as one multi-series ``Scalars``."""

    path: str
    fields: tuple[str, ...]


MASTER_GROUPS = (
    Group("/master/velocity", ("v_cmd_mps", "v_m_mps", "v_sd_mps")),
    Group("/master/state", ("x_m_m", "t_s")),
    Group("/master/force/device", ("f_h_N", "f_md_N", "f_m_N")),
    Group("/master/force/predicted", ("f_hat_N", "f_hat_raw_N")),
    Group("/master/energy/continuous", ("E_m_cont_J",)),
    Group("/master/energy/observer", ("W_J", "W_plus_J", "W_true_J")),
    Group("/master/energy/port", ("E_m_J", "P_m_W", "P_s_W")),
    Group("/master/pc/f_pc", ("f_pc_N",)),
    Group("/master/pc/v_pc", ("v_pc_mps",)),
    Group("/master/pc/alpha", ("alpha_m", "alpha_s_req", "alpha_s")),
    Group("/master/pc/case", ("case", "clipped", "guarded", "skipped")),
    Group("/master/network/safe", ("safe",)),
    Group("/master/energy/table1", ("W_table_J",)),
    Group("/master/estimator/theta", ("th_b1", "th_b2", "th_b3", "th_g1", "th_g2", "th_g3")),
    Group("/master/network/horizon", ("horizon",)),
    Group("/master/network/confirmed", ("W_true_n",)),
    Group("/master/tdpn/energy", ("E_in_m_J", "E_out_m_J", "E_diss_m_J", "E_in_s_rx_J")),
    Group("/master/wave", ("u_sqrtW", "v_sqrtW")),
)
SLAVE_GROUPS = (
    Group("/slave/velocity", ("v_sd_mps", "v_s_mps")),
    Group("/slave/command", ("v_m_mps", "v_pc_mps")),
    Group("/slave/force", ("f_s_N",)),
    Group("/slave/state", ("x_s_m",)),
    Group("/slave/energy/continuous", ("E_s_cont_J",)),
    Group("/slave/energy/port", ("E_s_J",)),
    Group("/slave/playout/slot", ("n", "applied_n")),
    Group("/slave/playout/late", ("missed",)),
    Group("/slave/network/safe", ("safe",)),
    Group("/slave/tdpn/energy", ("E_in_s_J", "E_out_s_J", "E_diss_s_J", "E_in_m_rx_J", "W_slave_J")),
    Group("/slave/tdpn/v_pc", ("v_pc_slave_mps",)),
    Group("/slave/tdpn/alpha", ("alpha_slave",)),
    Group("/slave/wave", ("u_sqrtW", "v_sqrtW")),
    Group("/slave/environment/force", ("f_s_true_N",)),
    Group("/slave/environment/contact", ("contact",)),
    Group("/slave/environment/stiffness", ("K_env_Npm",)),
    Group("/slave/sensor/position", ("x_s_meas_m",)),
    Group("/slave/sensor/velocity", ("v_s_meas_mps",)),
)
#: slave entities a recording made before they existed lacks: what they held then, from the others
#: (a perfect sensor, permanent contact; the stiffness unknown)
FILLED = {
    "/slave/environment/force": lambda c: {"f_s_true_N": c["f_s_N"]},
    "/slave/environment/contact": lambda c: {"contact": np.ones_like(c["f_s_N"])},
    "/slave/environment/stiffness": lambda c: {"K_env_Npm": np.full_like(c["f_s_N"], np.nan)},
    "/slave/sensor/position": lambda c: {"x_s_meas_m": c["x_s_m"]},
    "/slave/sensor/velocity": lambda c: {"v_s_meas_mps": c["v_s_mps"]},
}
#: faults, restarts, safe-state entries and verdict failures, as ``TextLog`` on the timelines
EVENTS = "/run/events"
#: real-time runs: how far behind the run the launcher's stream was at each of its polls [s]
LIVE_LAG = "/run/live/lag"
#: the run's properties (``Recorder.properties``): what it is, and how it ended
RUN_PROPERTIES = "run"
#: θ_true and ‖θ − θ_true‖/‖θ_true‖ per master tick, where the environment is linear
#: (:class:`tdpc_net.analysis.run_summary.RunSummary`)
THETA_TRUE_FIELDS = ("b1_true", "b2_true", "b3_true", "g1_true", "g2_true", "g3_true")
#: the tick index of each side is the ``tick`` timeline, not a series
TICK_FIELD = {"master": "n", "slave": "m"}
GROUPS = {"master": MASTER_GROUPS, "slave": SLAVE_GROUPS}
FIELDS = {"master": MASTER_FIELDS, "slave": SLAVE_FIELDS}

#: per executed tick of a real-time process: ``/timing/<role>``
TIMING_FIELDS = ("period_error_s", "step_s", "record_s", "missed_total")
#: per message the relay delivered, on ``time`` = stamp − t0 and ``wall`` = delivery:
#: ``/relay/<dir>/delay`` and ``/relay/<dir>/message``
RELAY_DELAY_FIELDS = ("profile_delay_s", "applied_delay_s")
RELAY_MESSAGE_FIELDS = RelayMessage._fields
#: a master's or slave's cumulative message counters, one row per block: ``/<role>/network/counts``
#: (``src``: its sender identity, 32 bits, exact in a float64)
COUNT_FIELDS = ("incarnation", "src", "sent", "received", "duplicates", "invalid")
#: cumulative counters of the relay, one row per block: ``/relay/<dir>/counts``
RELAY_COUNT_FIELDS = ("received", "invalid", "dropped", "duplicated", "reordered", "corrupted", "delivered")


def _check_partition() -> None:
    for role, groups in GROUPS.items():
        logged = [f for g in groups for f in g.fields] + [TICK_FIELD[role]]
        if sorted(logged) != sorted(FIELDS[role]):
            raise RuntimeError(f"recording layout of {role} does not cover its record fields once each")


_check_partition()


# --------------------------------------------------------------------------- writing

class Recorder:
    """Column blocks for one ``rerun.RecordingStream``, sent one block per :meth:`pump`.

    Used where nothing is paced (the launcher, offline runs, spool conversion):
    one ``send_columns`` costs ~275 µs from a 1 kHz loop, which is why the
    loops write :mod:`tdpc_net.io.spool` instead.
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
    """Per-tick records of one side, queued on :class:`Recorder` in blocks of ``block_ticks``.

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


#: series colours: the master side in blues and greens, the slave side in oranges and reds,
#: what needs both sides in purples — so that a panel of Fig. 6 tells the sides apart
_PALETTES = {
    "master": [(31, 119, 180), (44, 160, 44), (23, 190, 207), (100, 180, 255), (0, 100, 60), (120, 200, 120)],
    "slave": [(255, 127, 14), (214, 39, 40), (255, 200, 80), (180, 80, 40)],
    "relay": [(188, 189, 34), (227, 119, 194), (255, 255, 120), (200, 160, 255), (150, 150, 150),
              (214, 39, 40), (44, 160, 44)],
    "run": [(148, 103, 189), (227, 119, 194)],
    "timing": [(31, 119, 180), (255, 127, 14), (148, 103, 189), (214, 39, 40)],
    # what the environment really does, against what the slave's sensors say of it (the slave's colours)
    "slave/environment": [(140, 86, 75), (0, 0, 0)],
    "slave/sensor": [(255, 200, 80)],
}


def series_colors(path: str, n: int) -> list[tuple[int, int, int]]:
    """Colours of the ``n`` series of the entity at ``path``."""
    parts = path.strip("/").split("/")
    palette = _PALETTES.get("/".join(parts[:2])) or _PALETTES.get(parts[0], _PALETTES["run"])
    return [palette[i % len(palette)] for i in range(n)]


def open_stream(recording_id: str, *, save: str | Path | None = None, grpc_url: str | None = None) -> Any:
    """A recording stream of the shared application id, to a file and/or a viewer."""
    import rerun as rr

    stream = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    sinks = []
    if save is not None:
        sinks.append(rr.FileSink(str(save)))
    if grpc_url is not None:
        sinks.append(rr.GrpcSink(grpc_url))
    if sinks:
        stream.set_sinks(*sinks)
    return stream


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


def verdict_text(summary: dict[str, Any]) -> str:
    """The run's verdict in a few words: stable and passive, or what it was not."""
    if "error" in summary:
        return f"error: {summary['error']}"
    failed = [] if summary.get("stable") else ["not stable"]
    if not summary.get("passive"):
        failed.append(f"not passive ({' and '.join(energies_below(summary)) or 'energy'} below the bound)")
    dirs = summary.get("network_directions") or {}
    failed += [f"{d} not accounted" for d, x in dirs.items() if not x.get("accounted", True)]
    return "; ".join(failed) if failed else "stable and passive" + (", every message accounted" if dirs else "")


def name_and_properties(recorder: Any, *, scenario: str, profile: str | None, controller: str,
                        dt_s: float, duration_s: float, summary: dict[str, Any]) -> None:
    """The recording's name and its ``run`` properties: scenario, profile, controller, ΔT, verdict."""
    recorder.name(run_name(profile=profile, controller=controller, dt_s=dt_s))
    recorder.properties(RUN_PROPERTIES, {"scenario": scenario, "profile": profile or "constant",
                                         "controller": controller, "dt_s": dt_s, "duration_s": duration_s,
                                         "verdict": verdict_text(summary)})


#: an event's level by how its text begins (the launcher's events, docs/faults.md)
_LEVELS = (("fault:", "WARN"), ("the run ends", "ERROR"), ("stopping", "WARN"), ("watchdog", "ERROR"))


def queue_run_events(recorder: Any, summary: dict[str, Any], *, end_ns: int,
                     launcher_events: Any = (), t0_ns: int | None = None) -> None:
    """The launcher's events (stamped on its realtime clock) and the verdict's failures (at the
    run's end, ``end_ns`` on the ``time`` timeline) on ``/run/events``; each side's safe-state
    entries and exits are already there (:class:`tdpc_net.analysis.run_summary.RunSummary`).
    ``t0_ns``: the grid start on the realtime clock (real-time runs)."""
    for wall_ns, text in launcher_events:
        level = next((lv for prefix, lv in _LEVELS if text.startswith(prefix)), "INFO")
        time_ns = max(wall_ns - t0_ns, 0) if t0_ns is not None else 0
        recorder.event(text, level=level, time_ns=time_ns, wall_ns=wall_ns if t0_ns is not None else None)
    verdict = verdict_text(summary)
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
    rec = Recorder(stream)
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
        stream.flush()
    finally:
        stream.disconnect()
    return reader.error


# --------------------------------------------------------------------------- reading

@dataclass
class Recorded:
    """What :func:`read` found: series per entity and the static text documents."""

    #: entity path → {series name: values, and "@tick"/"@slot"/"@time_ns"/"@wall_ns" timelines}
    series: dict[str, dict[str, np.ndarray]]
    #: entity path → text
    documents: dict[str, str]
    recording_id: str | None = None
    #: the name the viewer shows (:func:`run_name`)
    name: str | None = None
    #: recording properties: group → {key: value}
    properties: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: ``/run/events``: {"time_ns", "wall_ns" (or None), "level", "text"}, in time order
    events: list[dict[str, Any]] = field(default_factory=list)

    def json(self, path: str) -> Any:
        """A JSON document, or None when the recording has none at ``path``."""
        text = self.documents.get(path)
        return None if text is None else json.loads(text)

    def columns(self, role: str) -> dict[str, np.ndarray]:
        """The per-tick record columns of one side, in tick order (as the run produced them)."""
        cols: dict[str, np.ndarray] = {}
        tick = None
        for g in GROUPS[role]:
            s = self.series.get(g.path)
            if s is None and g.path in FILLED and tick is not None:
                cols.update(FILLED[g.path](cols))
                continue
            if s is None:
                raise ValueError(f"recording has no {g.path}")
            if tick is None:
                tick = s["@tick"]
            elif not np.array_equal(s["@tick"], tick):
                raise ValueError(f"{g.path}: ticks differ from {GROUPS[role][0].path} "
                                 f"({len(s['@tick'])} vs {len(tick)} rows)")
            cols.update({f: s[f] for f in g.fields})
        cols[TICK_FIELD[role]] = tick
        return {f: cols[f] for f in FIELDS[role]}


class RecordedBuilder:
    """The :class:`Recorder` interface, collecting into a :class:`Recorded` (see :func:`read`)."""

    def __init__(self, recording_id: str | None = None):
        self.recording_id = recording_id
        self._names: dict[str, list[str]] = {}
        self._blocks: dict[str, list[tuple[dict, np.ndarray]]] = {}
        self._documents: dict[str, str] = {}
        self._name: str | None = None
        self._properties: dict[str, dict[str, Any]] = {}
        self._events: list[dict[str, Any]] = []
        self.pending: tuple = ()

    def names(self, path: str, names: Iterable[str]) -> None:
        self._names.setdefault(path, list(names))

    def document(self, path: str, text: str, *, markdown: bool = False) -> None:
        self._documents[path] = text

    def name(self, text: str) -> None:
        self._name = text

    def properties(self, name: str, values: dict[str, Any]) -> None:
        self._properties.setdefault(name, {}).update(values)

    def event(self, text: str, *, level: str, time_ns: int, wall_ns: int | None = None) -> None:
        self._events.append({"time_ns": int(time_ns), "wall_ns": None if wall_ns is None else int(wall_ns),
                             "level": level, "text": text})

    def queue(self, path: str, values: np.ndarray, *, tick: np.ndarray | None = None,
              slot: np.ndarray | None = None, time_ns: np.ndarray | None = None,
              wall_ns: np.ndarray | None = None) -> None:
        lines = {k: v for k, v in (("@tick", tick), ("@slot", slot), ("@time_ns", time_ns),
                                   ("@wall_ns", wall_ns)) if v is not None}
        if len(values):
            self._blocks.setdefault(path, []).append((lines, np.asarray(values, dtype=np.float64)))

    def pump(self) -> bool:
        return False

    def drain(self) -> None:
        pass

    def build(self, *, source: str = "recording") -> Recorded:
        series: dict[str, dict[str, np.ndarray]] = {}
        for ent, parts in self._blocks.items():
            values = np.concatenate([v for _, v in parts])
            keys = set(parts[0][0])
            if any(set(t) != keys for t, _ in parts):
                raise ValueError(f"{source}: {ent}: blocks with different timelines")
            lines = {k: np.concatenate([np.asarray(t[k], dtype=np.int64) for t, _ in parts]) for k in keys}
            order_key = "@tick" if "@tick" in lines else "@time_ns" if "@time_ns" in lines else None
            if order_key is not None:
                order = np.argsort(lines[order_key], kind="stable")
                values = values[order]
                lines = {k: v[order] for k, v in lines.items()}
            fields = self._names.get(ent) or [f"series_{i}" for i in range(values.shape[1])]
            if len(fields) != values.shape[1]:
                raise ValueError(f"{source}: {ent} has {values.shape[1]} series but names {fields}")
            s = typed_columns(values, fields)
            s.update(lines)
            series[ent] = s
        events = sorted(self._events, key=lambda e: e["time_ns"])
        return Recorded(series, dict(self._documents), self.recording_id, self._name,
                        {k: dict(v) for k, v in self._properties.items()}, events)


class Tee:
    """Several recorders as one (e.g. the Rerun stream and a :class:`RecordedBuilder`)."""

    def __init__(self, *recorders: Any):
        self.recorders = recorders

    @property
    def pending(self) -> bool:
        return any(r.pending for r in self.recorders)

    def names(self, path: str, names: Iterable[str]) -> None:
        names = list(names)
        for r in self.recorders:
            r.names(path, names)

    def document(self, path: str, text: str) -> None:
        for r in self.recorders:
            r.document(path, text)

    def queue(self, path: str, values: np.ndarray, **lines: Any) -> None:
        for r in self.recorders:
            r.queue(path, values, **lines)

    def name(self, text: str) -> None:
        for r in self.recorders:
            r.name(text)

    def properties(self, name: str, values: dict[str, Any]) -> None:
        for r in self.recorders:
            r.properties(name, values)

    def event(self, text: str, **where: Any) -> None:
        for r in self.recorders:
            r.event(text, **where)

    def pump(self) -> bool:
        return any([r.pump() for r in self.recorders])

    def drain(self) -> None:
        for r in self.recorders:
            r.drain()


def _timelines(rb: Any) -> dict[str, np.ndarray]:
    out = {}
    for name, key in (("tick", "tick"), ("slot", "slot"), ("time", "time_ns"), ("wall", "wall_ns")):
        if name in rb.schema.names:
            out[key] = rb.column(name).cast("int64").to_numpy()
    return out


def chunks(path: str | Path, *, static_only: bool = False) -> tuple[str, Iterator[Any]]:
    """(recording id, the file's chunks one at a time as it holds them); ``static_only``: names,
    documents, name and properties only.  Works on files without footer too (a SIGKILLed
    writer's), via the chunk stream."""
    import warnings

    import rerun.chunk as rc

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such recording")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")            # "no footer": read by scanning, as intended
            reader = rc.RrdReader(path)
            recs = reader.recordings()
    except RuntimeError as exc:                        # not an .rrd
        raise ValueError(f"{path}: not a readable Rerun recording ({exc})") from None
    if not recs:
        raise ValueError(f"{path}: no recording in this file")

    def each() -> Iterator[Any]:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                stream = reader.stream(store=recs[0])
                yield from (stream.filter(is_static=True) if static_only else stream)
        except RuntimeError as exc:                    # cut mid-frame
            raise ValueError(f"{path}: not a readable Rerun recording ({exc})") from None
    return recs[0].recording_id, each()


def replay_file(path: str | Path, sink: Any, *, static_only: bool = False) -> str:
    """Re-issue a ``.rrd``'s contents on a recorder, chunk by chunk as the file holds them
    (nothing is kept here): series names, documents, the name, properties, events and every
    ``Scalars`` block with its timelines (:func:`chunks`).  Returns the recording id."""
    recording_id, each = chunks(path, static_only=static_only)
    for chunk in each:
        replay_chunk(chunk, sink)
    return recording_id


def replay_chunk(chunk: Any, sink: Any) -> None:
    """One chunk of a file on a recorder (:func:`replay_file`)."""
    import pyarrow.compute as pc

    rb = chunk.to_record_batch()
    ent = chunk.entity_path
    cols = rb.schema.names
    last = rb.num_rows - 1                 # static data: the newest row of a chunk is what holds
    if last < 0:
        return
    if "SeriesLines:names" in cols:
        sink.names(ent, [str(x) for x in rb.column("SeriesLines:names")[last].as_py()])
    if "TextDocument:text" in cols:
        text = rb.column("TextDocument:text")[last].as_py()
        sink.document(ent, str(text[0] if isinstance(text, list) else text))
    if "RecordingInfo:name" in cols:
        sink.name(str(rb.column("RecordingInfo:name")[last].as_py()[0]))
    if ent.startswith("/__properties/"):
        sink.properties(ent.removeprefix("/__properties/"),
                        {c: rb.column(c)[last].as_py()[0] for c in cols if not c.startswith("rerun.")})
    if "TextLog:text" in cols:
        lines = _timelines(rb)
        for i in range(rb.num_rows):
            sink.event(str(rb.column("TextLog:text")[i].as_py()[0]),
                       level=str(rb.column("TextLog:level")[i].as_py()[0]),
                       time_ns=int(lines["time_ns"][i]) if "time_ns" in lines else 0,
                       wall_ns=int(lines["wall_ns"][i]) if "wall_ns" in lines else None)
    if "Scalars:scalars" in cols and rb.num_rows:
        flat = pc.list_flatten(rb.column("Scalars:scalars")).to_numpy(zero_copy_only=False)
        sink.queue(ent, flat.astype(np.float64).reshape(rb.num_rows, -1), **_timelines(rb))


def read(path: str | Path) -> Recorded:
    """Read a ``.rrd`` back into memory: every ``Scalars`` entity with its series names and
    timelines, documents, name, properties and events (:func:`replay_file`)."""
    out = RecordedBuilder()
    out.recording_id = replay_file(path, out)
    return out.build(source=str(path))


def load_result(recorded: Recorded, *, source: str = "recording") -> Any:
    """Rebuild a :class:`tdpc_net.simulator.SimResult` from a recording's columns and documents."""
    from ..scenario import from_dict
    from ..simulator import SimResult

    sc, info = recorded.json("/run/scenario"), recorded.json("/run/info")
    if sc is None or info is None:
        raise ValueError(f"{source}: no /run/scenario or /run/info document: not a tdpc-net run recording")
    return SimResult(from_dict(sc, source=f"{source}: /run/scenario"),
                     recorded.columns("master"), recorded.columns("slave"),
                     float(info["final_E_m_cont_J"]), float(info["final_E_s_cont_J"]),
                     dict(info.get("counts", {})), int(info["playout_ticks"]), info.get("profile"))
