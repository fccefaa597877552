"""``tdpc-net map X Y``: a stability map — every cell of two axes × controllers × profiles × seeds, offline.

Each cell is :func:`tdpc_net.maps.cell.run_cell` (the simulator, judged by the run's
verdict); the cells run side by side on this machine's cores (``--jobs``), or on a Dask
cluster (``--dask``, :mod:`tdpc_net.maps.dask_executor`), and are cached in ``--out``
as they finish, so a stopped map resumes where it stopped.  The table of every cell
(``cells.csv``, ``cells.parquet`` with the command and the scenario in its metadata)
and a Markdown summary (``summary.md``) go into ``--out``, and, where matplotlib is
installed, a picture per controller and profile (``maps/``, :mod:`tdpc_net.maps.picture`).
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from tdpc_net import profiles
from tdpc_net.maps import picture, table
from tdpc_net.maps.axes import Axis, parse_axis
from tdpc_net.maps.cache import CellCache
from tdpc_net.maps.cell import CellSpec
from tdpc_net.maps.executor import CellExecutor, ExecutorError, ProcessExecutor, run_cells
from tdpc_net.maps.summary import GOOD, summary_markdown, verdict_class
from tdpc_net.maps.verdict import WINDOW_S, VerdictWindow
from tdpc_net.scenario import Scenario, ScenarioError, check_history, to_dict

from . import exit_status
from .offline import available_cores
from .outputs import output_folder
from .progress import ProgressLine

log = logging.getLogger("tdpc_net.map")


def plan(args: argparse.Namespace, base: Scenario) -> tuple[Axis, Axis, list[dict[str, Any]], list[CellSpec]]:
    """The axes, and every cell as (its row's identity, its spec), in table order."""
    x, y = parse_axis(args.x, base=base), parse_axis(args.y, base=base)
    if x.key == y.key:
        raise ScenarioError(f"map: both axes sweep {x.key}")
    if args.seeds < 1:
        raise ScenarioError(f"map: --seeds {args.seeds}: need at least 1")
    delays = x.sets_delays or y.sets_delays
    if delays and args.profile:
        raise ScenarioError(f"map: an axis of {x.key if x.sets_delays else y.key} sets constant delays; "
                            "leave out --profile")
    profile_list: list[str | None] = [None] if delays or not args.profile else list(args.profile)
    loaded = {prof: profiles.load(prof) for prof in profile_list if prof is not None}   # a bad one stops it here
    seeds: list[int | None] = [None] if args.seeds == 1 else list(range(args.seeds))
    window_s = WINDOW_S if args.verdict_window is None else args.verdict_window
    try:
        VerdictWindow(window_s)
    except ValueError as exc:
        raise ScenarioError(f"map: --verdict-window {window_s}: {exc}") from None
    ids, specs = [], []
    for controller in args.controller:
        for prof in profile_list:
            for seed in seeds if prof is not None else [None]:
                for yv in y.values:
                    for xv in x.values:
                        sc = base.with_overrides({"controller.name": controller, **x.overrides(xv), **y.overrides(yv)})
                        if prof is not None:         # the history holds the profile's longest round trip
                            check_history(sc, profiles.max_round_trip_ticks(loaded[prof], sc.dt_ns))
                        name = "constant" if prof is None else Path(prof).stem
                        ids.append({"controller": controller, "profile": name, "seed": seed, x.key: xv, y.key: yv})
                        specs.append(CellSpec(sc, prof, seed, window_s))
    return x, y, ids, specs


def cell_executor(dask: str | None, jobs: int) -> CellExecutor:
    """``--dask ADDRESS|local`` → a Dask executor (``local``: ``jobs`` workers); none → ``jobs`` processes here."""
    if dask is None:
        return ProcessExecutor(jobs)
    from tdpc_net.maps.dask_executor import DaskExecutor
    return DaskExecutor(dask, workers=jobs)


def run(args: argparse.Namespace, base: Scenario) -> int:
    x, y, ids, specs = plan(args, base)
    jobs = available_cores() if args.jobs is None else args.jobs
    if jobs < 1:
        raise ScenarioError(f"map: --jobs {jobs}: need at least 1 process")
    out = output_folder(args.out or Path("maps") / time.strftime("%Y%m%d-%H%M%S"), "--out")
    cache = CellCache(out)
    progress = ProgressLine(enabled=args.log_level <= logging.INFO)
    t0, counts = time.monotonic(), {"done": 0, "cached": 0, "failed": 0}

    def done(i: int, cached: bool, metrics: dict[str, Any]) -> None:
        counts["done"] += 1
        counts["cached"] += cached
        counts["failed"] += verdict_class(metrics) != GOOD
        run_s = time.monotonic() - t0
        ran = counts["done"] - counts["cached"]
        left = (len(specs) - counts["done"]) * run_s / ran if ran else float("nan")
        progress.show(f"map: {counts['done']}/{len(specs)} cells ({counts['cached']} from the cache), "
                      f"{counts['failed']} not stable and passive, "
                      f"{ran / run_s if run_s > 0 else 0:.1f} cells/s, ~{left:.0f} s left")

    executor = cell_executor(args.dask, jobs)
    log.info(f"map: {len(specs)} cells on {executor.where} into {out}")
    try:
        results = run_cells(specs, cache=cache, executor=executor, done=done)
    except ExecutorError as exc:
        progress.clear()
        log.error(f"map: {exc}")
        return exit_status.FAILED
    finally:
        executor.close()
    progress.clear()
    rows = [{**i, **{k: v for k, v in m.items() if k not in i}} for i, m in zip(ids, results)]   # its identity first
    command = shlex.join(["tdpc-net", *sys.argv[1:]])
    csv_path, parquet_path = table.write(rows, out, command=command, scenario=to_dict(base))
    text = summary_markdown(x.key, len(x.values), y.key, len(y.values), rows)
    (out / "summary.md").write_text(text + f"\nmade by `{command}`\n", encoding="utf-8")
    print(text, end="")
    log.info(f"map: {len(specs)} cells in {time.monotonic() - t0:.1f} s ({counts['cached']} from the cache); "
             f"table {csv_path} and {parquet_path}")
    if args.pictures:
        try:
            pictures = picture.draw_maps(rows, x=x, y=y, out=out, layer=args.layer)
            log.info(f"map: {len(pictures) // 2} pictures in {out / 'maps'} (PNG and SVG)")
        except picture.MissingExtra as exc:
            log.warning(f"map: no pictures: {exc}")
    return exit_status.OK
