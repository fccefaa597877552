"""Running a map's missing cells: the finished ones from the cache, the others on an executor.

:func:`run_cells` is the one place of the bookkeeping — the cache read first, identical
specs run once, each result cached as it arrives, ``done`` per cell — whatever runs
the cells: a :class:`CellExecutor` only runs the cells it is given and yields each
result as it comes.  :class:`ProcessExecutor` runs them side by side on this machine's
cores; :class:`tdpc_net.maps.dask_executor.DaskExecutor` on a Dask cluster.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import closing
from typing import Any, Callable, Generator, Mapping, Protocol, Sequence

from .cache import CellCache
from .cell import CellSpec, run_cell


#: what :meth:`CellExecutor.map_unordered` yields: (a cell's key, its metrics) as each cell finishes
Arriving = Generator[tuple[str, dict[str, Any]], None, None]


class ExecutorError(RuntimeError):
    """The cells could not all run (a cluster lost or unreachable, a process dead): the cache keeps those that finished."""


#: what an :class:`ExecutorError` tells the user to do
RESUME_HINT = "the cells that finished are in the map's cache: run the same command again to resume"


class CellExecutor(Protocol):
    """What runs a map's missing cells."""

    #: where the cells run, for the log ("2 processes", "the Dask cluster at tcp://…")
    where: str

    def map_unordered(self, todo: Mapping[str, CellSpec]) -> Arriving:
        """Run every cell of ``todo`` (its key → its spec) once; yield (key, metrics) as each finishes."""
        ...

    def close(self) -> None:
        """Release what the executor holds (processes, a cluster's connection)."""
        ...


class ProcessExecutor:
    """The cells side by side on this machine, one process each, up to ``jobs`` at once.

    Parameters
    ----------
    jobs
        How many cells run at once; 1 runs them one by one in this process.
    """

    def __init__(self, jobs: int):
        if jobs < 1:
            raise ValueError(f"jobs = {jobs}: must be at least 1")
        self.jobs = jobs
        self.where = f"{jobs} process{'es' if jobs > 1 else ''}"

    def map_unordered(self, todo: Mapping[str, CellSpec]) -> Arriving:
        if self.jobs == 1 or len(todo) <= 1:
            for k, s in todo.items():
                yield k, run_cell(s)
            return
        # spawned, not forked: a worker starts from a clean interpreter whatever threads this one has
        with ProcessPoolExecutor(max_workers=min(self.jobs, len(todo)),
                                 mp_context=multiprocessing.get_context("spawn")) as pool:
            running: dict[Future, str] = {pool.submit(run_cell, s): k for k, s in todo.items()}
            while running:
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for f in finished:
                    k = running.pop(f)
                    try:
                        metrics = f.result()
                    except BrokenProcessPool:       # a worker died (killed, out of memory): the pool is gone
                        raise ExecutorError(f"a process running the map's cells died; {RESUME_HINT}") from None
                    yield k, metrics

    def close(self) -> None:
        """Nothing to release: each :meth:`map_unordered` has its own pool."""


def run_cells(specs: Sequence[CellSpec], *, cache: CellCache, executor: CellExecutor,
              done: Callable[[int, bool, dict[str, Any]], None] = lambda i, cached, metrics: None) -> list[dict[str, Any]]:
    """Every cell's metrics, in the order of ``specs``.

    Parameters
    ----------
    specs
        The cells, in table order; identical specs run once.
    cache
        Where finished cells are: read first, and each result written to it as it arrives.
    executor
        What runs the cells the cache lacks.
    done
        Called as ``done(i, cached, metrics)`` once per spec ``i``: at once for a cached one, else as it finishes.

    Returns
    -------
    list of dict
        The metrics of each spec, in the order of ``specs``.
    """
    keys = [s.key() for s in specs]
    results: dict[str, dict[str, Any]] = {}
    for k in keys:
        if k not in results and (hit := cache.get(k)) is not None:
            results[k] = hit
    waiting: dict[str, list[int]] = {}              # a missing cell → the specs that are it
    for i, k in enumerate(keys):
        if k in results:
            done(i, True, results[k])
        else:
            waiting.setdefault(k, []).append(i)
    todo = {k: specs[where[0]] for k, where in waiting.items()}
    if todo:
        with closing(executor.map_unordered(todo)) as arriving:
            for k, metrics in arriving:
                results[k] = metrics
                cache.put(k, metrics)
                for i in waiting[k]:
                    done(i, False, metrics)
    return [results[k] for k in keys]
