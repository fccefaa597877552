"""``tdpc-net report --spools DIR``: a run's recording and summary, rebuilt from the spools in its folder.

A launcher that was killed (or whose host died) leaves its run folder behind:
each process's spool ``<role>.spool`` (and ``<role>.K.spool`` of a restarted one),
complete — a demo's processes end their run when the launcher's liveliness is
gone (docs/faults.md) — and the launcher's own ``launcher.spool`` with the run's
scenario and info as they were last written.  This replays them in order, as the
launcher would have, into a new recording (``--save``, default ``DIR/run.rrd``)
with the summary, and returns the summary (docs/recording.md).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from tdpc_net.analysis import report
from tdpc_net.io import spool
from tdpc_net.scenario import from_dict

from . import transport
from .collector import Collector

#: how much of each spool a pass takes: the roles advance together, and memory stays that of a pass
PASS_BYTES = 8 << 20


def spool_documents(path: Path) -> dict[str, str]:
    """The documents of a spool."""
    static = report.Static()
    spool.replay(spool.SpoolReader(path).read_new(), static)
    return static.documents


def incarnations(folder: Path, role: str) -> list[int]:
    """The restarts of a role whose spools are in the folder (``<role>.K.spool``), in order."""
    found = [int(m.group(1)) for p in folder.glob(f"{role}.*.spool")
             if (m := re.fullmatch(rf"{role}\.(\d+)\.spool", p.name))]
    return sorted(found)


def rebuild(folder: Path, save: Path) -> dict[str, Any]:
    """Replay the spools of ``folder`` into ``save``; the run's summary (as the demo's, with an
    event that says it was rebuilt, and ``recording``)."""
    launcher = folder / "launcher.spool"
    if not launcher.is_file():
        raise ValueError(f"{launcher}: no such file: not a demo's run folder (the folder its log names, "
                         "or its --out)")
    documents = spool_documents(launcher)
    if "/run/scenario" not in documents or "/run/info" not in documents:
        raise ValueError(f"{launcher}: no /run/scenario or /run/info document")
    sc = from_dict(json.loads(documents["/run/scenario"]), source=f"{launcher}: /run/scenario")
    info = json.loads(documents["/run/info"])
    info["events"] = [*info.get("events", []),
                      f"rebuilt from the spools in {folder}: the launcher did not finish the run"]
    collector = Collector(save, info["session"], folder, None, scenario=sc, playout_ticks=int(info["playout_ticks"]),
                          profile=info["profile"])
    if info.get("t0_ns"):
        collector.started(int(info["t0_ns"]))
    for role in transport.ROLES:
        for k in incarnations(folder, role):
            collector.add_incarnation(role, k)
    while collector.poll(max_bytes=PASS_BYTES):
        pass
    collector.poll(final=True)
    info["events"] += collector.errors
    documents["/run/info"] = json.dumps(info)
    return collector.finish(documents, collector.summarize(documents))
