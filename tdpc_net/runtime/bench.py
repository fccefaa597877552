"""``tdpc-net bench``: the figures whose targets the README names ("Performance"), measured, as one JSON object.

* master step time, median and p99, at k = 50 (ΔT = 10 ms) and k = 500
  (ΔT = 1 ms, the same 0.5 s round trip): every ``MasterCore.step`` of a full
  closed-loop run is timed, so the inputs and the horizon are the real ones.
  The step is the observer + estimator update + k-step prediction + Table I
  controller, plus the device's exact one-tick update and the log record;
* the slave step (measure + actuate) on the paper's spring–damper, exact, and on
  ``wall-contact``'s wall, sub-stepped Runge–Kutta (docs/design.md §3.15), at 10 and 1 ms;
* the offline simulator's real-time factor (simulated s / wall s) at 10 ms and
  1 ms, median of ``repeats`` runs (min and max reported too);
* the recording's cost per sample (one tick of one side, all its entities):
  writing the spool in the loop (what a 1 kHz process pays), turning a spool
  into Rerun (what the launcher pays), and — the reason for the spool — a Rerun
  ``send_columns`` per block made from a 1 kHz paced loop.

``--realtime``: relay accuracy and pacing of real demos, recording on.
``--map``: ``tdpc-net map`` of round trip 0–2 s × K 1–200 N/m (log), ptdpc-anchored,
beside the same cells one by one through ``simulate`` (docs/maps.md, "Speed").
``--dask``: one map's cells on a local Dask cluster of 1 worker, then of 2, and on
this machine's processes (1, then 2), each into a fresh cache: wall times and speed-ups,
beside the machine's own floor (two busy processes beside one).
"""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from tdpc_net.controllers import registry
from tdpc_net.maps.cache import CellCache
from tdpc_net.maps.cell import CellSpec, run_cell
from tdpc_net.maps.executor import CellExecutor, ProcessExecutor, run_cells
from tdpc_net.scenario import Scenario
from tdpc_net.simulator import simulate

from .child import command
from .offline import available_cores

TARGETS = {"master_step_median_us_max": 30.0, "rtf_10ms_min": 300.0, "rtf_1ms_min": 30.0,
           "map_50x50_10ms_s_max": 60.0}


def _step_stats(dt_s: float, duration_s: float) -> dict[str, Any]:
    sc = Scenario().with_overrides({"timing.dt_s": dt_s, "timing.duration_s": duration_s})
    res = simulate(sc, clock_ns=time.perf_counter_ns)
    if res.master_step_ns is None:        # timed: simulate was given a clock
        raise RuntimeError("simulate kept no step times")
    us = res.master_step_ns[sc.round_trip_ticks:] / 1e3  # steady state: full horizon
    return {"k": sc.round_trip_ticks, "dt_s": dt_s, "steps": int(us.size),
            "median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99)),
            "max_us": float(us.max())}


def _slave_step_stats(scenario: str, dt_s: float, duration_s: float) -> dict[str, Any]:
    """``SlaveCore.measure`` + ``actuate`` per tick, on a shipped scenario's environment, the paper's command."""
    from tdpc_net.messages import ForwardPacket
    from tdpc_net.scenario import load
    from tdpc_net.slave import SlaveCore

    sc = load(scenario).with_overrides({"timing.dt_s": dt_s, "timing.duration_s": duration_s})
    slave = SlaveCore(sc, 0, control=registry.slave(sc))
    a, w = sc.operator.amplitude_mps, 2 * np.pi * sc.operator.frequency_hz
    ns = []
    for m in range(sc.n_ticks):
        pkt = ForwardPacket(m, a * float(np.sin(w * m * dt_s)), 0.0)
        t0 = time.perf_counter_ns()
        slave.measure(m)
        slave.actuate(m, (pkt,))
        ns.append(time.perf_counter_ns() - t0)
    us = np.array(ns) / 1e3
    return {"scenario": scenario, "dt_s": dt_s, "steps": int(us.size), "median_us": float(np.median(us)),
            "p99_us": float(np.percentile(us, 99)), "max_us": float(us.max())}


def _rtf(dt_s: float, duration_s: float, repeats: int) -> dict[str, Any]:
    sc = Scenario().with_overrides({"timing.dt_s": dt_s, "timing.duration_s": duration_s})
    factors = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(sc)
        factors.append(duration_s / (time.perf_counter() - t0))
    return {"dt_s": dt_s, "simulated_s": duration_s, "runs": repeats,
            "median": statistics.median(factors), "min": min(factors), "max": max(factors)}


def _recording_cost(duration_s: float, tmp: Path) -> dict[str, Any]:
    """Per-sample cost of the recording path, on a 1 ms run's real records."""
    from tdpc_net.io import entities, rerun_writer, spool

    sc = Scenario().with_overrides({"timing.dt_s": 0.001, "timing.duration_s": duration_s})
    res = simulate(sc)
    out: dict[str, Any] = {}
    for role in ("master", "slave"):
        cols = getattr(res, role)
        rows = list(zip(*(cols[f].tolist() for f in entities.FIELDS[role])))
        writer = spool.SpoolWriter(tmp / f"{role}.spool")
        table = rerun_writer.TickTable(writer, role, sc.dt_ns, 100, t0_ns=0)
        t0 = time.perf_counter_ns()
        for r in rows:                         # what the loop does per tick (append, then pump)
            table.append(r)
            table.poll()
            writer.drain()
        table.flush()
        writer.close()
        spool_ns = time.perf_counter_ns() - t0
        stream = rerun_writer.open_stream(f"bench-{role}", save=tmp / f"{role}.rrd")
        rec = rerun_writer.RerunRecorder(stream)
        t0 = time.perf_counter_ns()
        spool.replay(spool.SpoolReader(writer.path).read_new(), rec)
        rec.drain()
        stream.flush()
        stream.disconnect()
        rerun_ns = time.perf_counter_ns() - t0
        out[role] = {"samples": len(rows), "entities": len(entities.GROUPS[role]),
                     "spool_write_us_per_sample": spool_ns / len(rows) / 1e3,
                     "spool_to_rerun_us_per_sample": rerun_ns / len(rows) / 1e3,
                     "spool_bytes_per_sample": writer.path.stat().st_size / len(rows),
                     "rrd_bytes_per_sample": (tmp / f"{role}.rrd").stat().st_size / len(rows)}
    out["rerun_send_in_paced_loop_us"] = _paced_send_cost(tmp / "paced.rrd")
    return out


def _paced_send_cost(path: Path, ticks: int = 3000) -> dict[str, float]:
    """``send_columns`` of a 100-row block, once per tick of a 1 kHz loop that sleeps between ticks."""
    from tdpc_net.io import rerun_writer

    stream = rerun_writer.open_stream("bench-paced", save=path)
    rec = rerun_writer.RerunRecorder(stream)
    block = np.random.default_rng(0).random((100, 3))
    tick = np.arange(100)
    cost = []
    deadline = time.monotonic_ns()
    for _ in range(ticks):
        deadline += 1_000_000
        time.sleep(max(deadline - time.monotonic_ns(), 0) / 1e9)
        rec.queue("/bench/block", block, tick=tick, time_ns=tick * 1_000_000)
        t0 = time.perf_counter_ns()
        rec.pump()
        cost.append(time.perf_counter_ns() - t0)
    stream.disconnect()
    us = np.array(cost) / 1e3
    return {"blocks": ticks, "p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)),
            "max": float(us.max())}


def run(*, repeats: int = 5, duration_s: float = 20.0) -> dict[str, Any]:
    simulate(Scenario().with_overrides({"timing.duration_s": 2.0}))   # warm caches and clocks
    k50 = _step_stats(0.01, duration_s)
    k500 = _step_stats(0.001, duration_s)
    rtf10 = _rtf(0.01, duration_s, repeats)
    rtf1 = _rtf(0.001, duration_s, repeats)
    slave = {f"{name}_{round(dt * 1e3)}ms": _slave_step_stats(name, dt, min(duration_s, 10.0))
             for name in ("paper", "wall-contact") for dt in (0.01, 0.001)}
    with tempfile.TemporaryDirectory(prefix="tdpc-bench-") as tmp:
        rec_cost = _recording_cost(duration_s, Path(tmp))
    return {
        "master_step": {"k50": k50, "k500": k500},
        "slave_step": slave,
        "simulator_real_time_factor": {"dt_10ms": rtf10, "dt_1ms": rtf1},
        "recording_cost": rec_cost,
        "targets": TARGETS,
        "meets_targets": bool(
            k50["median_us"] <= TARGETS["master_step_median_us_max"]
            and k500["median_us"] <= TARGETS["master_step_median_us_max"]
            and rtf10["median"] >= TARGETS["rtf_10ms_min"]
            and rtf1["median"] >= TARGETS["rtf_1ms_min"]),
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                    "numpy": np.__version__, "platform": platform.platform()},
    }


def _map_wall(specs: list[CellSpec], executor: CellExecutor, tmp: Path) -> dict[str, Any]:
    """One map of ``specs`` on ``executor`` into a fresh cache: its wall time (the executor already up)."""
    t0 = time.perf_counter()
    run_cells(specs, cache=CellCache(Path(tempfile.mkdtemp(dir=tmp))), executor=executor)
    wall = time.perf_counter() - t0
    return {"map_s": wall, "cells_per_s": len(specs) / wall}


def _parallel_floor(n: int = 30_000_000) -> dict[str, Any]:
    """What two processes get here beside one: a pure-Python loop alone, then two at once (a shared
    machine's other work shows as a speed-up below 2)."""
    loop = [sys.executable, "-c", f"sum(range({n}))"]
    t0 = time.perf_counter()
    subprocess.run(loop, check=True)
    one = time.perf_counter() - t0
    t0 = time.perf_counter()
    pair = [subprocess.Popen(loop) for _ in range(2)]
    if any(p.wait() for p in pair):
        raise RuntimeError("the parallel floor's loop failed")
    two = time.perf_counter() - t0
    return {"one_process_s": one, "two_processes_s": two, "speedup_2_vs_1": 2 * one / two}


def run_dask(*, cells: int = 40, duration_s: float = 20.0) -> dict[str, Any]:
    """The same map of ``cells`` paper-scenario cells (``environment.K`` from 1 to 200, log) on a
    ``LocalCluster`` of 1 worker and of 2 (one thread each, 127.0.0.1), then on 1 and 2 local processes.

    Each run is timed from the first cell submitted to the last one cached, into a fresh
    cache; a cluster's start (``start_s``) and its workers' first, short cell (``warm_s``:
    the imports) apart.  A pool of processes is started by its map: its ``map_s`` has
    their start.  Needs the ``dask`` extra.
    """
    from tdpc_net.maps.dask_executor import DaskExecutor

    sc = Scenario().with_overrides({"timing.duration_s": duration_s})
    ks = [math.exp(math.log(200.0) * i / (cells - 1)) for i in range(cells)]
    # every cell its own 20 s, none run on to the verdict's window: cells of one cost, the executors' scaling
    # alone (a map's window cells make a tail: the last long cell runs with one worker busy)
    specs = [CellSpec(sc.with_overrides({"environment.K": k}), verdict_window_s=0.0) for k in ks]
    warm = CellSpec(sc.with_overrides({"timing.duration_s": 1.0}), verdict_window_s=0.0)
    out: dict[str, Any] = {"cells": cells, "scenario": "paper", "duration_s": duration_s, "dt_s": sc.timing.dt_s}
    load0 = os.getloadavg()[0]                  # a shared machine's other work, beside the figures
    out["floor"] = _parallel_floor()
    with tempfile.TemporaryDirectory(prefix="tdpc-bench-") as tmp:
        for workers in (1, 2):
            t0 = time.perf_counter()
            with DaskExecutor("local", workers=workers) as ex:
                client = ex.connect()
                client.wait_for_workers(workers)
                start = time.perf_counter() - t0
                client.run(run_cell, warm)          # each worker's one-time imports, not its cells' time
                warm_s = time.perf_counter() - t0 - start
                out[f"dask_{workers}_workers"] = {"start_s": start, "warm_s": warm_s,
                                                  **_map_wall(specs, ex, Path(tmp))}
        run_cell(warm)                              # this process too (--jobs 1 runs here); --jobs 2's spawn counts
        for jobs in (1, 2):
            out[f"processes_{jobs}"] = _map_wall(specs, ProcessExecutor(jobs), Path(tmp))
    out["dask_speedup_2_vs_1"] = out["dask_1_workers"]["map_s"] / out["dask_2_workers"]["map_s"]
    out["processes_speedup_2_vs_1"] = out["processes_1"]["map_s"] / out["processes_2"]["map_s"]
    out["machine"] = {"python": platform.python_version(), "cpus": os.cpu_count(),
                      "cores_available": available_cores(),
                      "load_average_1min": {"before": load0, "after": os.getloadavg()[0]}}
    return out


#: the map of the README's speed figure: round trip 0–2 s × K 1–200 N/m (log), ptdpc-anchored, 20 s cells
MAP_AXES = ("round_trip_s=0:2:{n}", "environment.K=1:200:{n}:log")


def run_map(*, side: int = 50, dt_s: float = 0.01, duration_s: float = 20.0, sample: int = 20,
            jobs: int | None = None) -> dict[str, Any]:
    """``tdpc-net map`` of ``side × side`` cells, timed from its command line to its exit, into a fresh folder;
    beside it the same cells one by one through :func:`~tdpc_net.simulator.simulate` and the metrics in this
    process (what a loop around ``simulate`` costs), and ``sample`` of them through ``tdpc-net simulate``
    (a process each), scaled to the map.
    """
    from tdpc_net.maps.axes import parse_axis

    axes = [a.format(n=side) for a in MAP_AXES]
    out: dict[str, Any] = {"cells": side * side, "axes": axes, "controller": "ptdpc-anchored", "dt_s": dt_s,
                           "duration_s": duration_s, "load_before": os.getloadavg()[0],
                           **_map_command_wall(axes, dt_s=dt_s, duration_s=duration_s, jobs=jobs)}
    base = Scenario().with_overrides({"controller.name": "ptdpc-anchored", "timing.dt_s": dt_s,
                                      "timing.duration_s": duration_s})
    x, y = parse_axis(axes[0], base=base), parse_axis(axes[1], base=base)
    scenarios = [base.with_overrides({**x.overrides(xv), **y.overrides(yv)}) for yv in y.values for xv in x.values]
    out.update(_one_by_one(scenarios))
    out["map_speedup_vs_one_by_one"] = out["one_by_one_simulate_s"] / out["map_s"]
    step = max(1, len(scenarios) // sample)
    picked = scenarios[::step][:sample]
    t0 = time.perf_counter()
    for sc in picked:
        subprocess.run([*command(), "simulate", "--controller", "ptdpc-anchored", "--dt", repr(dt_s),
                        "--duration", repr(duration_s), "--tf", repr(sc.delay.tf_s), "--tb", repr(sc.delay.tb_s),
                        "--set", f"environment.K={sc.environment.K!r}", "--json", "-q"],
                       check=True, stdout=subprocess.DEVNULL)
    per = (time.perf_counter() - t0) / len(picked)
    out["one_by_one_command"] = {"cells_timed": len(picked), "per_cell_s": per,
                                 "map_estimate_s": per * len(scenarios),
                                 "map_speedup_vs_one_by_one": per * len(scenarios) / out["map_s"]}
    out["load_after"] = os.getloadavg()[0]
    out["machine"] = {"python": platform.python_version(), "cpus": os.cpu_count()}
    if (side, dt_s, duration_s) == (50, 0.01, 20.0):
        out["target_map_s"] = TARGETS["map_50x50_10ms_s_max"]
        out["meets_target"] = out["map_s"] <= TARGETS["map_50x50_10ms_s_max"]
    return out


def _map_command_wall(axes: list[str], *, dt_s: float, duration_s: float, jobs: int | None) -> dict[str, Any]:
    """``tdpc-net map`` of the axes into a fresh folder: its wall time, and what its table says it ran."""
    with tempfile.TemporaryDirectory(prefix="tdpc-bench-map-") as tmp:
        argv = [*command(), "map", *axes, "--controller", "ptdpc-anchored", "--dt", repr(dt_s),
                "--duration", repr(duration_s), "-q", "--no-pictures", "--out", tmp]
        if jobs is not None:
            argv += ["--jobs", str(jobs)]
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        with open(Path(tmp) / "cells.csv", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    windowed = [r for r in rows if float(r["verdict_s"]) > float(r["duration_s"])]
    return {"map_s": wall, "cells_per_s": len(rows) / wall,
            "stopped_early": sum(1 for r in rows if r["stopped_s"] != ""), "judged_on_window": len(windowed),
            "simulated_s": sum(float(r["duration_s"]) for r in rows)
            + sum(float(r["verdict_s"]) - float(r["duration_s"]) for r in windowed)}


def _one_by_one(scenarios: list[Scenario]) -> dict[str, Any]:
    """Each scenario through ``simulate`` and the metrics, one after the other here; the time of each phase."""
    from tdpc_net import metrics
    from tdpc_net.simulator import Simulation

    metrics.compute(simulate(scenarios[0].with_overrides({"timing.duration_s": 1.0})))   # the one-time imports
    phases = dict.fromkeys(("build_s", "ticks_s", "columns_s", "metrics_s"), 0.0)
    t0 = time.perf_counter()
    for sc in scenarios:                        # simulate(sc), metrics.compute: what a loop around them costs
        a = time.perf_counter()
        sim = Simulation(sc)
        b = time.perf_counter()
        sim.advance(sc.n_ticks)
        c = time.perf_counter()
        result = sim.result()
        d = time.perf_counter()
        metrics.compute(result)
        e = time.perf_counter()
        for k, v in zip(phases, (b - a, c - b, d - c, e - d)):
            phases[k] += v
    ticks = sum(sc.n_ticks for sc in scenarios)
    return {"one_by_one_simulate_s": time.perf_counter() - t0,
            "one_by_one_where": {**phases, "ticks_us_per_tick": 1e6 * phases["ticks_s"] / ticks}}


REALTIME_TARGETS = {"relay_delay_error_p99_us_max": 1000.0, "period_error_p99_us_max_1ms": 500.0,
                    "missed_fraction_max_1ms": 0.001, "missed_deadlines_max_10ms": 0}


def _steal_ms() -> float | None:
    """Hypervisor steal time of the whole machine so far [ms] (``/proc/stat``), or None."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _steal_since(start_ms: float | None) -> float | None:
    now = _steal_ms()
    return None if start_ms is None or now is None else round(now - start_ms, 1)


def _bare_loop(dt_s: float, duration_s: float) -> dict[str, Any]:
    """The machine's own floor: the project's Pacer with no work, alone, for ``duration_s``."""
    from .pacing import Pacer
    dt_ns = round(dt_s * 1e9)
    steal0 = _steal_ms()
    pacer = Pacer(time.monotonic_ns() + 50_000_000, dt_ns, round(duration_s / dt_s))
    while pacer.next() is not None:
        pass
    s = pacer.summary()
    return {"dt_s": dt_s, "duration_s": duration_s, "missed_deadlines": s["missed_deadlines"],
            "missed_fraction": s["missed_fraction"], "period_error_us": s["period_error_us"],
            "cpu_share": s["cpu_share"], "steal_ms": _steal_since(steal0)}


def _demo(dt_s: float, duration_s: float, tmp: Path) -> dict[str, Any]:
    steal0 = _steal_ms()
    save = tmp / f"demo-{dt_s * 1e3:g}ms.rrd"
    p = subprocess.run([*command(), "demo", "--dt", repr(dt_s),
                        "--duration", repr(duration_s), "--json", "--save", str(save)],
                       capture_output=True, text=True, timeout=duration_s + 120)
    if p.returncode != 0:
        raise RuntimeError(f"demo at ΔT = {dt_s} s failed ({p.returncode}):\n{p.stderr[-2000:]}")
    m = json.loads(p.stdout)
    return {
        "dt_s": dt_s, "duration_s": duration_s, "stable": m["stable"],
        "timing": m["timing"], "relay_delay_error_us": m["relay_delay_error_us"],
        "cpu_s": {r: round(u["cpu_user_s"] + u["cpu_sys_s"], 2) for r, u in m["usage"].items()},
        # a share of one core over the loop (every thread of the process), start-up excluded
        "cpu_share": {**{r: m["timing"][r]["cpu_share"] for r in m["timing"]},
                      "relay": m["usage"]["relay"].get("loop_cpu_share")},
        "accounted": all(x["accounted"] for x in m["network_directions"].values()),
        "steal_ms": _steal_since(steal0),
        "recording": {"record_us_per_tick": {r: m["timing"][r].get("record_us") for r in m["timing"]},
                      "launcher_cpu_s": round(m["usage"]["launcher"]["cpu_user_s"]
                                              + m["usage"]["launcher"]["cpu_sys_s"], 2),
                      "rrd_bytes": save.stat().st_size},
    }


#: the emulated device's tracking may differ from the built-in model's by this much (docs/devices.md)
DEVICE_TRACKING_RATIO_MAX = 1.10


def run_device(*, duration_s: float = 20.0) -> dict[str, Any]:
    """The master's device as the built-in model and as the emulated device process (``master.device =
    external``), real demos of the same length at 10 ms and at 1 ms in one session: stability, both
    energies, tracking and their ratio, and what the transport between device and master adds."""
    out: dict[str, Any] = {"duration_s": duration_s, "tracking_ratio_max": DEVICE_TRACKING_RATIO_MAX}
    with tempfile.TemporaryDirectory(prefix="tdpc-bench-device-") as tmp:
        for dt_s in (0.01, 0.001):
            row = {device: _device_demo(dt_s, duration_s, device, Path(tmp)) for device in ("model", "external")}
            row["tracking_ratio"] = row["external"]["rms_track_mps"] / row["model"]["rms_track_mps"]
            out[f"{dt_s * 1e3:g}ms"] = row
    out["meets_target"] = all(out[k]["tracking_ratio"] <= DEVICE_TRACKING_RATIO_MAX
                              and out[k]["external"]["stable"] and out[k]["external"]["passive"]
                              for k in ("10ms", "1ms"))
    return out


def _demo_summary(dt_s: float, duration_s: float, flags: tuple[str, ...], save: Path) -> dict[str, Any]:
    """A demo's printed summary; a demo that printed none (not one that judged its run unstable) fails."""
    p = subprocess.run([*command(), "demo", "--dt", repr(dt_s), "--duration", repr(duration_s), "--json", *flags,
                        "--save", str(save)], capture_output=True, text=True, timeout=duration_s + 120)
    if not p.stdout:
        raise RuntimeError(f"demo {' '.join(flags)} at ΔT = {dt_s} s failed ({p.returncode}):\n{p.stderr[-2000:]}")
    return dict(json.loads(p.stdout))


def _device_demo(dt_s: float, duration_s: float, device: str, tmp: Path) -> dict[str, Any]:
    """One demo with ``master.device = device``: its verdict, energies, tracking; the device contract's figures."""
    m = _demo_summary(dt_s, duration_s, ("--set", f"master.device={device}"), tmp / f"{device}.rrd")
    keys = ("stable", "passive", "min_E_cont_J", "min_W_true_J", "rms_track_mps", "rms_force_transparency_N")
    row: dict[str, Any] = {k: m[k] for k in keys} | {"missed": {r: t["missed_deadlines"] for r, t in m["timing"].items()}}
    if device == "external":
        master, process = m["device"]["master"], m["device"]["process"]
        row["device"] = {"states": master["states"], "gaps": master["gaps"], "safe_ticks": master["safe_ticks"],
                         "state_age_us": master["state_age_us"], "force_age_us": process["force_age_us"],
                         "E_m_cont_J": {"master": master["E_m_cont_J"], "device": process["E_m_cont_J"]},
                         "period_error_us": process["timing"]["period_error_us"],
                         "missed": process["timing"]["missed_deadlines"], "cpu_share": process["timing"]["cpu_share"]}
    return row


#: the slaves ``bench --robot`` runs side by side: (name, demo flags)
ROBOT_RUNS = (("built-in", ()), ("robot", ("--set", "slave.robot=external")),
              ("mujoco", ("--scenario", "mujoco-spring", "--set", "slave.robot=external")))


def run_robot(*, duration_s: float = 20.0, dt_s: float = 0.001) -> dict[str, Any]:
    """What a robot process costs beside the built-in slave: real demos of the same length in one session —
    the slave stepping its own arm, the emulated robot (the built-in arm behind the robot contract) and
    the MuJoCo robot (``mujoco-spring``, the same system) — each side's step time and CPU share, the
    robot process's at its 1 kHz, tracking and energies; and the arm's step alone, in-process."""
    out: dict[str, Any] = {"duration_s": duration_s, "dt_s": dt_s}
    with tempfile.TemporaryDirectory(prefix="tdpc-bench-robot-") as tmp:
        for name, flags in ROBOT_RUNS:
            out[name] = _robot_demo(dt_s, duration_s, name, flags, Path(tmp))
    out["slave_step_in_process"] = {name: _slave_step_stats(name, dt_s, duration_s)
                                    for name in ("paper", "mujoco-spring")}
    return out


def _robot_demo(dt_s: float, duration_s: float, name: str, flags: tuple[str, ...], tmp: Path) -> dict[str, Any]:
    """One demo of ``bench --robot``: its verdict, energies, tracking, the slave's and the robot's timing."""
    m = _demo_summary(dt_s, duration_s, flags, tmp / f"{name}.rrd")
    keys = ("stable", "passive", "min_E_cont_J", "min_W_true_J", "rms_track_mps")
    slave = m["timing"]["slave"]
    row: dict[str, Any] = {k: m[k] for k in keys} | {
        "slave": {"step_us": slave["step_us"], "cpu_share": slave["cpu_share"], "missed": slave["missed_deadlines"]}}
    if "robot" in m:
        robot, link = m["robot"]["process"], m["robot"]["slave"]
        row["robot"] = {"period_s": robot["period_s"], "step_us": robot["timing"]["step_us"],
                        "cpu_share": robot["timing"]["cpu_share"], "missed": robot["timing"]["missed_deadlines"],
                        "period_error_us": robot["timing"]["period_error_us"], "state_age_us": link["state_age_us"],
                        "max_rss_mib": robot["usage"]["max_rss_mib"],
                        "E_s_cont_J": {"slave": link["E_s_cont_J"], "robot": robot["E_s_cont_J"]}}
    return row


def run_realtime(*, duration_1ms_s: float = 20.0, duration_10ms_s: float = 60.0) -> dict[str, Any]:
    """Relay accuracy and pacing of real demos (1 kHz, then 100 Hz), as one object.

    Beside the demos, ``floors`` from the same run: a bare Pacer loop alone on the
    machine for the 1 kHz demo's time (what any process here can get), the step
    alone, a Zenoh put/echo round trip, and two paced processes that only exchange a
    frame per tick each way for that time (what a paced endpoint costs with no work:
    its ``cpu_share`` is the least a master or slave can take); beside each demo the
    hypervisor steal time, so that a missed target can be told apart from the
    machine's floor.
    """
    from .pingpong import exchange, probe
    floors = {"bare_loop_1ms": _bare_loop(0.001, duration_1ms_s),
              "step_alone_1ms": {"master": _step_stats(0.001, 6.0), "slave": _slave_step_stats("paper", 0.001, 6.0)},
              "zenoh_round_trip_1ms": probe(n=2000, dt_s=0.001),
              "paced_exchange_1ms": exchange(n=round(duration_1ms_s / 0.001), dt_s=0.001)}
    with tempfile.TemporaryDirectory(prefix="tdpc-bench-") as tmp:
        fast = _demo(0.001, duration_1ms_s, Path(tmp))
        slow = _demo(0.01, duration_10ms_s, Path(tmp))
    t = REALTIME_TARGETS
    relay_ok = all(v["p99"] <= t["relay_delay_error_p99_us_max"]
                   for run in (fast, slow) for v in run["relay_delay_error_us"].values())
    fast_ok = all(x["period_error_us"]["p99"] <= t["period_error_p99_us_max_1ms"]
                  and x["missed_fraction"] <= t["missed_fraction_max_1ms"] for x in fast["timing"].values())
    slow_ok = all(x["missed_deadlines"] <= t["missed_deadlines_max_10ms"] for x in slow["timing"].values())
    return {"floors": floors, "demo_1ms": fast, "demo_10ms": slow, "targets": t,
            "meets_targets": {"relay_accuracy": relay_ok, "pacing_1ms": fast_ok, "pacing_10ms": slow_ok},
            "machine": {"python": platform.python_version(), "cpus": os.cpu_count()}}
