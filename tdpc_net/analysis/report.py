"""The summary of a run, computed from its recording (:mod:`tdpc_net.io.readback`).

``tdpc-net demo`` prints it for the run it just made and ``tdpc-net report
RUN.rrd`` prints it again from the saved file: both feed what was recorded, in
order, to a :class:`tdpc_net.analysis.run_summary.RunSummary` (the demo while it
records, ``report`` from the file's chunks) and call :func:`realtime_summary`,
so the two agree.  The metrics are those of ``tdpc-net simulate --json``
(:func:`tdpc_net.metrics.compute`, which an offline recording's summary still
is); a real-time run adds per-process timing, per-direction network accounting,
the relay's delay error, the round trip and the live view's lag, from the
recorded streams and the processes' reports.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from .. import metrics
from ..io.readback import Recorded, load_result, read, replay_file
from ..io.recorder import NullRecorder
from ..scenario import from_dict
from .run_summary import Incarnations, RunSummary

ROLES = ("master", "slave", "relay")


def network_directions(reports: dict[str, dict[str, Any]],
                       processes: Incarnations | None = None) -> dict[str, dict[str, Any]]:
    """Per-direction accounting, sender → relay → receiver, from the processes' reports.

    Where a master or slave was restarted (``processes`` saw more than one incarnation of it),
    each direction is accounted per incarnation instead (:func:`per_incarnation`)."""
    mrep, srep, rrep = reports["master"], reports["slave"], reports["relay"]
    rc = rrep.get("counts", {})
    dirs = {}
    for d, tx, rx in (("fwd", mrep, srep), ("bwd", srep, mrep)):
        c = rc.get(d, {})
        r = rx.get("rx", {})
        x = {
            "sent": tx.get("sent", 0), "relay_received": c.get("received", 0),
            "relay_invalid": c.get("invalid", 0),
            "dropped_by_profile": c.get("dropped", 0), "duplicated": c.get("duplicated", 0),
            "reordered": c.get("reordered", 0), "corrupted": c.get("corrupted", 0),
            "delivered": c.get("delivered", 0), "in_flight_at_end": c.get("in_flight_at_end", 0),
            "out_of_order": c.get("out_of_order", 0),
            "received": r.get("received", 0), "duplicates_at_receiver": r.get("duplicates", 0),
            "invalid": r.get("invalid", 0),
        }
        relay_ok = (x["relay_received"] - x["dropped_by_profile"] + x["duplicated"]
                    == x["delivered"] + x["in_flight_at_end"])
        if processes is not None and any(len(processes.seen[role]) > 1 for role in ("master", "slave")):
            x.update(per_incarnation(d, x, reports, processes))
            x["accounted"] = bool(relay_ok and x["accounted"])
        else:
            # the receivers' CRC rejects every corrupted copy, and anything else they find
            # invalid came from outside the run (still counted)
            x["accounted"] = bool(
                x["sent"] == x["relay_received"] and relay_ok
                and x["received"] + x["duplicates_at_receiver"] == x["delivered"] - x["corrupted"]
                and x["invalid"] >= x["corrupted"])
        dirs[d] = x
    dirs["fwd"]["late_at_slave"] = srep["core"]["late"]
    dirs["fwd"]["missed_slots_at_slave"] = srep["core"]["missed"]
    dirs["bwd"]["stale_at_master"] = mrep["core"]["stale"]
    return dirs


def per_incarnation(d: str, x: dict[str, Any], reports: dict[str, dict[str, Any]],
                    processes: Incarnations) -> dict[str, Any]:
    """One direction's accounting across a restart (docs/faults.md, "Accounting across a restart").

    Each incarnation of the sender and the receiver counts with its report if it wrote
    one (it ran to the end), else with its last counters row (≤ one block before it
    died).  A dead sender is credited with what the relay received from its identity
    (``received_by_src``), and what it had counted as sent beyond that died with it.  The
    copies delivered that no incarnation counted (received, duplicate or invalid) died
    with a dead receiver: there must be no more of them than the relay delivered between
    its last row and its successor's first tick (or the end).  Returns ``sent``, ``received``,
    ``duplicates_at_receiver``, ``invalid``, ``incarnations``, ``died_with`` and ``accounted``.
    """
    sender, receiver = ("master", "slave") if d == "fwd" else ("slave", "master")
    by_src = (reports["relay"].get("received_by_src") or {}).get(d, {})
    dt_s = reports[receiver]["dt_ns"] / 1e9
    rows: list[dict[str, Any]] = []
    died: dict[str, dict[str, int]] = {}

    def counted(role: str, k: int, c: dict[str, int]) -> tuple[dict[str, int], bool]:
        rep = reports[role]
        if rep.get("incarnation", 0) == k and rep.get("src") == c["src"]:
            return {"sent": rep["sent"], **{f: rep["rx"][f] for f in ("received", "duplicates", "invalid")}}, True
        return c, False

    sent = unseen = 0
    for k, c in sorted(processes.seen[sender].items()):
        n, reported = counted(sender, k, c)
        seen = int(by_src.get(str(c["src"]), 0))
        if reported:
            sent += n["sent"]
        else:
            sent += max(n["sent"], seen)
            lost = max(n["sent"] - seen, 0)
            unseen += lost
            died.setdefault(f"{sender}.{k}", {})["sent_never_at_relay"] = lost
        rows.append({"process": f"{sender}.{k}", "sends": True, "sent": n["sent"], "relay_received": seen,
                     "counted_by": "its report" if reported else "its last record"})
    received = duplicates = invalid = window = 0
    incs = sorted(processes.seen[receiver].items())
    for i, (k, c) in enumerate(incs):
        n, reported = counted(receiver, k, c)
        received, duplicates, invalid = (received + n["received"], duplicates + n["duplicates"],
                                         invalid + n["invalid"])
        if not reported:
            after = incs[i + 1][1]["first_tick"] * dt_s if i + 1 < len(incs) else None
            w = processes.deliveries_between(d, (c["last_tick"] + 1) * dt_s, after)
            window += w
            died.setdefault(f"{receiver}.{k}", {})["delivered_after_its_last_record"] = w
        rows.append({"process": f"{receiver}.{k}", "sends": False, "received": n["received"],
                     "duplicates": n["duplicates"], "invalid": n["invalid"],
                     "counted_by": "its report" if reported else "its last record"})
    # the valid copies delivered that no incarnation counted: they died with a dead receiver
    uncounted = x["delivered"] - x["corrupted"] - (received + duplicates)
    for who in died.values():
        who.setdefault("delivered_after_its_last_record", 0)
    ok = (sent - unseen == x["relay_received"] and 0 <= uncounted <= window
          and invalid + window >= x["corrupted"])
    return {"sent": sent, "received": received, "duplicates_at_receiver": duplicates, "invalid": invalid,
            "uncounted_at_receivers": uncounted, "incarnations": rows, "died_with": died, "accounted": bool(ok)}


def realtime_counts(dirs: dict[str, dict[str, Any]], reports: dict[str, dict[str, Any]]) -> dict[str, int]:
    """The ``network`` counters of ``simulate --json``, filled from a real-time run."""
    mc, sc = reports["master"]["core"], reports["slave"]["core"]
    counts = {}
    for d in ("fwd", "bwd"):
        x = dirs[d]
        counts.update({f"{d}_sent": x["sent"], f"{d}_delivered": x["received"],
                       f"{d}_dropped": x["dropped_by_profile"], f"{d}_duplicated": x["duplicated"],
                       f"{d}_invalid": x["invalid"], f"{d}_in_flight": x["in_flight_at_end"]})
    counts.update(slave_late=sc["late"], slave_duplicate=sc["duplicate"], slave_missed=sc["missed"],
                  master_stale=mc["stale"], master_truncated=mc["truncated"], master_skipped=mc["skipped"],
                  master_too_old=mc["too_old"], master_rebooked=mc["rebooked"],
                  master_from_future=mc["from_future"], slave_from_future=sc["from_future"])
    return counts


def reports_of(documents: dict[str, str]) -> dict[str, dict[str, Any] | None]:
    """Each process's ``/<role>/report`` document (None where it wrote none)."""
    return {role: json.loads(documents[f"/{role}/report"]) if f"/{role}/report" in documents else None
            for role in ROLES}


def summarize(recorded: Recorded, *, source: str = "recording") -> dict[str, Any]:
    """The run's summary from a recording read into memory (:func:`tdpc_net.io.readback.read`).

    An offline run's: :func:`tdpc_net.metrics.compute` on its columns.  A real-time
    run's: the same as :func:`summarize_file` of its file (its series fed, entity by
    entity, to a :class:`RunSummary`).
    """
    info = recorded.json("/run/info")
    if info is None:
        raise ValueError(f"{source}: no /run/info document: not a tdpc-net run recording")
    if info.get("kind") != "realtime":
        out = metrics.compute(load_result(recorded, source=source))
        out["recording_id"] = recorded.recording_id
        return out

    def feed(rs: RunSummary) -> None:
        for path, s in recorded.series.items():
            names = [k for k in s if not k.startswith("@")]
            rs.names(path, names)
            rs.queue(path, np.column_stack([np.asarray(s[k], dtype=np.float64) for k in names]),
                     **{k[1:]: v for k, v in s.items() if k.startswith("@")})
    return _streamed(recorded.documents, set(recorded.series), feed, recording_id=recorded.recording_id,
                     source=source)


class Static(NullRecorder):
    """A recording's static parts (:func:`tdpc_net.io.readback.replay_file` with ``static_only``,
    or a spool's frames, :func:`tdpc_net.io.spool.replay`): its documents, and the entities that
    name their series."""

    def __init__(self) -> None:
        self.documents: dict[str, str] = {}
        self.entities: set[str] = set()

    def names(self, path: str, names: Iterable[str]) -> None:
        self.entities.add(path)

    def document(self, path: str, text: str, *, markdown: bool = False) -> None:
        self.documents[path] = text


def summarize_file(path: str | Path) -> dict[str, Any]:
    """``tdpc-net report FILE``: the run's summary, from the file.

    A real-time recording is read twice, neither time into memory: its static parts
    (documents, which entities it has), then its chunks into a :class:`RunSummary` —
    so a recording of an hour at 1 kHz is summarised in the memory of a minute's.
    An offline run's recording is read into memory (:func:`summarize`).  A merge of a
    run's per-process files (``rerun rrd merge``, ``tdpc-net merge``) has no launcher's
    ``/run/info``: the processes' reports stand in for it (:func:`run_info`).
    """
    static = Static()
    recording_id = replay_file(path, static, static_only=True)
    info = run_info(static.documents)
    if info is None:
        raise ValueError(f"{path}: no /run/info document nor the processes' reports: not a tdpc-net run recording")
    if info.get("kind") != "realtime":
        return summarize(read(path), source=str(path))
    return _streamed(static.documents, static.entities, lambda rs: replay_file(path, rs),
                     recording_id=recording_id, source=str(path))


def run_info(documents: dict[str, str]) -> dict[str, Any] | None:
    """The run's ``/run/info`` — the launcher's, or, where no launcher wrote one (a multi-host run's
    files merged, a killed launcher's spools), what the processes' reports say of the run."""
    if "/run/info" in documents:
        return json.loads(documents["/run/info"])
    reports = reports_of(documents)
    if not any(reports.values()):
        return None
    relay = reports["relay"] or {}
    playout = [rep["playout_ticks"] for rep in (reports["master"], reports["slave"]) if rep and "playout_ticks" in rep]
    t0 = [rep["t0_ns"] for rep in reports.values() if rep and "t0_ns" in rep]
    return {"kind": "realtime", "session": next(rep["session"] for rep in reports.values() if rep),
            "profile": relay.get("profile"), "tf_s": relay.get("tf_s"), "tb_s": relay.get("tb_s"),
            "playout_ticks": playout[0] if playout else 0, "t0_ns": t0[0] if t0 else None,
            "wall_s": None, "events": []}


def _streamed(documents: dict[str, str], present: set[str], feed: Callable[[RunSummary], Any], *,
              recording_id: str | None, source: str) -> dict[str, Any]:
    """A real-time recording's summary: a :class:`RunSummary` of its documents' scenario, fed by
    ``feed``, then :func:`realtime_summary`."""
    if "/run/scenario" not in documents:
        raise ValueError(f"{source}: no /run/scenario document: not a tdpc-net run recording")
    info = run_info(documents)
    if info is None:
        raise ValueError(f"{source}: no /run/info document and no process's report: not a run recording")
    sc = from_dict(json.loads(documents["/run/scenario"]), source=f"{source}: /run/scenario")
    rs = RunSummary(sc, playout_ticks=int(info["playout_ticks"]), present=present, t0_ns=info.get("t0_ns"))
    feed(rs)
    rs.finish()
    return realtime_summary(documents, rs, recording_id=recording_id)


def realtime_summary(documents: dict[str, str], rs: RunSummary, *, recording_id: str | None) -> dict[str, Any]:
    """A real-time run's summary: metrics, timing and network, from its documents (the run info and
    the processes' reports) and a :class:`RunSummary` that took its records (and finished).

    A run whose processes did not all report (a process that was killed, or never
    started) gives ``{"error": …}`` with what is known.
    """
    info = run_info(documents) or {}
    events = info.get("events", [])
    found = reports_of(documents)
    missing = [r for r, rep in found.items() if not rep or "core" not in rep and r != "relay"]
    if missing or "counts" not in (found["relay"] or {}):
        return {"error": f"no report from {', '.join(missing) or 'the relay'}", "events": events}
    reports = {r: rep for r, rep in found.items() if rep is not None}      # every process reported
    dirs = network_directions(reports, rs.processes)
    counts = realtime_counts(dirs, reports)
    if rs.n_rows["master"] == 0 or rs.n_rows["slave"] == 0:
        return {"error": "stopped early, before the first tick", "events": events,
                "network_directions": dirs, "network": counts}
    summary = rs.metrics(profile=info.get("profile"), counts=counts,
                         final_E_m_cont_J=float(reports["master"]["final_E_cont_J"]),
                         final_E_s_cont_J=float(reports["slave"]["final_E_cont_J"]))
    summary.update(
        tf_s=info["tf_s"], tb_s=info["tb_s"], realtime=True, wall_s=info.get("wall_s"),
        stopped_early=any(bool(rep.get("stopped_early")) for rep in reports.values()),
        timing={role: reports[role].get("timing") for role in ("master", "slave")},
        usage={role: reports[role].get("usage") for role in ROLES},
        relay_delay_error_us=rs.relay_delay_error_us(), network_directions=dirs, events=events,
        recording_id=recording_id)
    if "device" in reports["master"]:          # master.device = "external": the device contract's counts
        summary["device"] = {"master": reports["master"]["device"],
                             "events": reports["master"].get("device_events", [])}
    if "robot" in reports["slave"]:            # slave.robot = "external": the robot contract's counts
        summary["robot"] = {"slave": reports["slave"]["robot"], "events": reports["slave"].get("robot_events", [])}
    if "operator" in reports["master"]:        # operator.excitation = "live": the command's samples
        summary["operator"] = reports["master"]["operator"]
    rt = rs.round_trip_summary()
    if rt is not None:
        summary["round_trip"] = rt
    summary["live_lag_s"] = rs.live_lag_s()
    incomplete = {role: rows.incomplete for role, rows in rs.rows.items() if rows.incomplete}
    if incomplete:
        summary["incomplete_rows"] = incomplete
    return summary
