"""An offline run (:class:`tdpc_net.simulator.SimResult`) saved as one ``.rrd``, laid out as a
real-time run's recording (:mod:`tdpc_net.io.entities`), the streams that need both sides
computed by the same :class:`tdpc_net.analysis.run_summary.RunSummary`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..io.json_text import dumps
from ..io.entities import FIELDS
from ..io.rerun_writer import (FILE_FLUSH_TIMEOUT_S, RerunRecorder, Tee, TickTable, blueprint, close_stream,
                               name_and_properties, open_stream, plant_properties, queue_run_events)
from ..scenario import to_dict
from .run_summary import RunSummary
from .verdict import verdict_text


def run_info(result: Any) -> dict[str, Any]:
    """What a recording needs beside the per-tick columns to rebuild the run's result."""
    return {"profile": result.profile, "playout_ticks": result.playout_ticks,
            "final_E_m_cont_J": result.final_E_m_cont_J, "final_E_s_cont_J": result.final_E_s_cont_J,
            "counts": dict(result.counts)}


def save_result(result: Any, path: str | Path, *, recording_id: str,
                summary: dict[str, Any] | None = None, summary_md: str | None = None,
                scenario_name: str = "paper") -> None:
    """Write an offline run (:class:`tdpc_net.simulator.SimResult`) as one ``.rrd``.

    ``summary_md``: the summary as the command printed it, kept as ``/run/summary.md``.
    """
    stream = open_stream(recording_id, save=path)
    try:
        stream.send_blueprint(blueprint())
        rec = RerunRecorder(stream)
        rec.document("/run/scenario", dumps(to_dict(result.scenario)))
        rec.document("/run/info", dumps({"kind": "offline", **run_info(result)}))
        sc = result.scenario
        if summary is not None:
            rec.document("/run/summary", dumps(summary))
            verdict = verdict_text(summary)
            name_and_properties(rec, scenario=scenario_name, profile=result.profile, controller=sc.controller.name,
                                dt_s=sc.timing.dt_s, duration_s=sc.n_ticks * sc.timing.dt_s, verdict=verdict,
                                plant=plant_properties(sc.slave))
            queue_run_events(rec, verdict, end_ns=sc.n_ticks * sc.dt_ns)
        if summary_md is not None:
            rec.document("/run/summary.md", summary_md, markdown=True)
        # what needs both sides, and the safe-state events
        both = RunSummary(sc, playout_ticks=result.playout_ticks, out=rec, relay=False)
        for role, cols in (("master", result.master), ("slave", result.slave)):
            table = np.column_stack([np.asarray(cols[f], dtype=np.float64) for f in FIELDS[role]])
            TickTable(Tee(rec, both), role, sc.dt_ns, max(len(table), 1)).queue_table(table)
        both.finish()
        rec.drain()
    finally:
        failed = close_stream(stream, sink=str(path), timeout_s=FILE_FLUSH_TIMEOUT_S)
    if failed:
        raise OSError(failed)
