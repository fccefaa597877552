"""The summary of a run, computed from its recording (:mod:`tdpc_net.io.recording`).

``tdpc-net demo`` prints it for the run it just made and ``tdpc-net report
RUN.rrd`` prints it again from the saved file: both call :func:`summarize`
on what was recorded, so the two agree.  The metrics are those of
``tdpc-net simulate --json`` (:func:`tdpc_net.metrics.compute`); a real-time
run adds per-process timing, per-direction network accounting and the relay's
delay error, all from the recorded streams and the processes' reports.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import metrics
from ..io.recording import LIVE_LAG, Recorded, load_result
from . import round_trip

ROLES = ("master", "slave", "relay")


def percentiles_us(values_us: np.ndarray) -> dict[str, float]:
    """p50, p99 and max of a sample [µs]; NaN when it is empty."""
    if values_us.size == 0:
        return {"p50": math.nan, "p99": math.nan, "max": math.nan}
    return {"p50": float(np.percentile(values_us, 50)), "p99": float(np.percentile(values_us, 99)),
            "max": float(np.max(values_us))}


def relay_delay_error_us(recorded: Recorded) -> dict[str, dict[str, float]]:
    """|applied − profile delay| percentiles per direction, from ``/relay/<dir>/delay``."""
    out = {}
    for d in ("fwd", "bwd"):
        s = recorded.series.get(f"/relay/{d}/delay")
        if s is not None:
            out[d] = percentiles_us(np.abs(s["applied_delay_s"] - s["profile_delay_s"]) * 1e6)
    return out


def network_directions(reports: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per-direction accounting, sender → relay → receiver, from the processes' reports."""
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
        # the receivers' CRC rejects every corrupted copy, and anything else they find
        # invalid came from outside the run (still counted)
        x["accounted"] = bool(
            x["sent"] == x["relay_received"]
            and x["relay_received"] - x["dropped_by_profile"] + x["duplicated"]
            == x["delivered"] + x["in_flight_at_end"]
            and x["received"] + x["duplicates_at_receiver"] == x["delivered"] - x["corrupted"]
            and x["invalid"] >= x["corrupted"])
        dirs[d] = x
    dirs["fwd"]["late_at_slave"] = srep["core"]["late"]
    dirs["fwd"]["missed_slots_at_slave"] = srep["core"]["missed"]
    dirs["bwd"]["stale_at_master"] = mrep["core"]["stale"]
    return dirs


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


def reports_of(recorded: Recorded) -> dict[str, dict[str, Any] | None]:
    return {role: recorded.json(f"/{role}/report") for role in ROLES}


def summarize(recorded: Recorded, *, source: str = "recording") -> dict[str, Any]:
    """The run's summary from its recording: metrics, and for a real-time run timing and network.

    A real-time recording whose processes did not all report (a process that
    was killed, or never started) gives ``{"error": …}`` with what is known.
    """
    info = recorded.json("/run/info")
    if info is None:
        raise ValueError(f"{source}: no /run/info document: not a tdpc-net run recording")
    if info.get("kind") != "realtime":
        out = metrics.compute(load_result(recorded, source=source))
        out["recording_id"] = recorded.recording_id
        return out
    events = info.get("events", [])
    reports = reports_of(recorded)
    missing = [r for r, rep in reports.items() if not rep or "core" not in rep and r != "relay"]
    if missing or "counts" not in reports["relay"]:
        return {"error": f"no report from {', '.join(missing) or 'the relay'}", "events": events}
    dirs = network_directions(reports)
    counts = realtime_counts(dirs, reports)
    result = load_result(recorded, source=source)
    if len(result.master["n"]) == 0 or len(result.slave["n"]) == 0:
        return {"error": "stopped early, before the first tick", "events": events,
                "network_directions": dirs, "network": counts}
    result.counts = counts
    summary = metrics.compute(result)
    summary.update(
        tf_s=info["tf_s"], tb_s=info["tb_s"], realtime=True, wall_s=info.get("wall_s"),
        stopped_early=any(bool(rep.get("stopped_early")) for rep in reports.values()),
        timing={role: reports[role].get("timing") for role in ("master", "slave")},
        usage={role: reports[role].get("usage") for role in ROLES},
        relay_delay_error_us=relay_delay_error_us(recorded), network_directions=dirs, events=events,
        recording_id=recorded.recording_id)
    rt = round_trip.from_recorded(recorded, result.master, dt_ns=result.scenario.dt_ns,
                                  playout_ticks=result.playout_ticks)
    if rt is not None:
        summary["round_trip"] = round_trip.summary(rt, result.scenario.timing.dt_s)
    summary["live_lag_s"] = live_lag_s(recorded)
    return summary


def live_lag_s(recorded: Recorded) -> dict[str, Any] | None:
    """How far behind the run the launcher's stream was at its polls (docs/recording.md, "Live view"):
    p50, p99 and max [s] of the newest and of the oldest master tick each poll sent, and the polls."""
    lag = recorded.series.get(LIVE_LAG)
    if lag is None or not len(lag["newest_lag_s"]):
        return None

    def stats(x: np.ndarray) -> dict[str, float]:
        return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(np.max(x))}
    return {"newest": stats(lag["newest_lag_s"]), "oldest": stats(lag["oldest_lag_s"]),
            "polls": int(len(lag["newest_lag_s"]))}
