"""Running a map's missing cells side by side on this machine's cores; the finished ones from the cache."""

from __future__ import annotations

import multiprocessing
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Callable, Sequence

from .cache import CellCache
from .cell import CellSpec, run_cell


def run_cells(specs: Sequence[CellSpec], *, cache: CellCache, jobs: int,
              done: Callable[[int, bool], None] = lambda i, cached: None) -> list[dict[str, Any]]:
    """Every cell's metrics, in the order of ``specs``: from ``cache`` where finished, else run
    on up to ``jobs`` processes (each result cached as it comes); ``done(i, cached)`` per cell.

    Identical specs run once.
    """
    if jobs < 1:
        raise ValueError(f"jobs = {jobs}: must be at least 1")
    keys = [s.key() for s in specs]
    results: dict[str, dict[str, Any]] = {}
    for k in keys:
        if k not in results and (hit := cache.get(k)) is not None:
            results[k] = hit
    waiting: dict[str, list[int]] = {}              # a missing cell → the specs that are it
    for i, k in enumerate(keys):
        if k in results:
            done(i, True)
        else:
            waiting.setdefault(k, []).append(i)
    todo = {k: specs[where[0]] for k, where in waiting.items()}
    if jobs == 1 or len(todo) <= 1:
        for k, s in todo.items():
            results[k] = run_cell(s)
            cache.put(k, results[k])
            for i in waiting[k]:
                done(i, False)
    else:
        # spawned, not forked: a worker starts from a clean interpreter whatever threads this one has
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo)),
                                 mp_context=multiprocessing.get_context("spawn")) as pool:
            running: dict[Future, str] = {pool.submit(run_cell, s): k for k, s in todo.items()}
            while running:
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for f in finished:
                    k = running.pop(f)
                    results[k] = f.result()
                    cache.put(k, results[k])
                    for i in waiting[k]:
                        done(i, False)
    return [results[k] for k in keys]
