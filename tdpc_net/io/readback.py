"""Reading a run's Rerun recording back: the file's chunks replayed on a recorder, or collected in memory
into the columns the run produced (:func:`read`), and the run's result rebuilt from them.

Read with Rerun's own reader (``rerun.chunk.RrdReader``); files without a footer
(a SIGKILLed writer's) are read by scanning their chunk stream.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from ..columns import typed_columns
from .entities import FIELDS, FILLED, GROUPS, TICK_FIELD
from .recorder import RunRecorder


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
        tick: np.ndarray | None = None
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
        if tick is None:
            raise ValueError(f"recording has no {role} entities")
        cols[TICK_FIELD[role]] = tick
        return {f: cols[f] for f in FIELDS[role]}


class RecordedBuilder:
    """A :class:`tdpc_net.io.recorder.RunRecorder` collecting into a :class:`Recorded` (see :func:`read`)."""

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


def replay_file(path: str | Path, sink: RunRecorder, *, static_only: bool = False) -> str:
    """Re-issue a ``.rrd``'s contents on a recorder, chunk by chunk as the file holds them
    (nothing is kept here): series names, documents, the name, properties, events and every
    ``Scalars`` block with its timelines (:func:`chunks`).  Returns the recording id."""
    recording_id, each = chunks(path, static_only=static_only)
    for chunk in each:
        replay_chunk(chunk, sink)
    return recording_id


def replay_chunk(chunk: Any, sink: RunRecorder) -> None:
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
