"""``tdpc-net merge``: the per-process recordings of one run (several hosts) as one, with its summary.

On several hosts each process writes its own ``<role>.rrd`` (docs/runtime.md,
"Several hosts"), each with the run's scenario and the process's report.  This
reads them together — their chunks interleaved by the ``time`` timeline, so that
the summary's joins wait for a few blocks, not for a whole file — into one
recording laid out as a demo's: every process's streams, those that need both
sides, the summary, the run's name and properties (docs/recording.md).
``rerun rrd merge`` of the same files also gives a recording ``tdpc-net report``
summarises the same way, but it writes the files one after the other: the
summary's joins then hold a whole side's rows, ~1 KB per tick.
"""

from __future__ import annotations

import heapq
import json
from pathlib import Path
from typing import Any, Iterator

from tdpc_net.analysis import report
from tdpc_net.io import readback
from tdpc_net.scenario import from_dict

from .collector import RunRecording


def _time_ns(chunk: Any) -> int:
    """Where a chunk begins on the ``time`` timeline (static chunks: before everything)."""
    rb = chunk.to_record_batch()
    if "time" not in rb.schema.names or not rb.num_rows:
        return -1
    return int(rb.column("time").cast("int64")[0].as_py())


def interleaved(paths: list[Path]) -> Iterator[Any]:
    """The chunks of several files, the next one always the earliest of each file's next
    (each file's own order kept)."""
    streams = [readback.chunks(p)[1] for p in paths]
    heap = []
    for i, s in enumerate(streams):
        if (c := next(s, None)) is not None:
            heap.append((_time_ns(c), i, c))
    heapq.heapify(heap)
    while heap:
        _, i, chunk = heapq.heappop(heap)
        yield chunk
        if (c := next(streams[i], None)) is not None:
            heapq.heappush(heap, (_time_ns(c), i, c))


def merge(paths: list[Path], save: Path) -> dict[str, Any]:
    """Merge a run's per-process recordings into ``save``; the run's summary (``recording`` added)."""
    static = report.Static()
    ids = {p: readback.replay_file(p, static, static_only=True) for p in paths}
    if len(set(ids.values())) > 1:
        raise ValueError("merge: the files are of different runs (recording ids "
                         + ", ".join(f"{p}: {i}" for p, i in ids.items()) + ")")
    documents = static.documents
    info = report.run_info(documents)
    if info is None or "/run/scenario" not in documents:
        raise ValueError(f"merge: {', '.join(map(str, paths))}: no /run/scenario or process report: "
                         "not the recordings of a tdpc-net run")
    documents["/run/info"] = json.dumps(info)
    sc = from_dict(json.loads(documents["/run/scenario"]), source="merge: /run/scenario")
    out = RunRecording(save, next(iter(ids.values())), None, scenario=sc, playout_ticks=int(info["playout_ticks"]),
                       profile=info["profile"], present=static.entities)
    if info.get("t0_ns"):
        out.started(int(info["t0_ns"]))
    for chunk in interleaved(paths):
        readback.replay_chunk(chunk, out.tee)
        out.rerun.drain()
    out.summary.finish()
    return out.finish({k: v for k, v in documents.items() if k.startswith("/run/")}, out.summarize(documents))
