"""A run's records as they stream in: one side's rows assembled from its entities, and rows kept by
index until the other side's rows that need them have come.

A recording holds each side's per-tick record as a dozen entities (groups of
fields, :data:`tdpc_net.io.entities.GROUPS`), sent block by block: the launcher
takes them from the spools as the children write them, ``tdpc-net report`` from
the file's chunks.  Blocks of one entity come in tick order; blocks of different
entities come interleaved and cut differently.  :class:`TickRows` gives the
side's whole rows back, in tick order, as soon as every entity has them.
"""

from __future__ import annotations

from collections import deque
from functools import reduce
from typing import Iterable

import numpy as np

from ..columns import typed_columns
from ..io.entities import FIELDS, FILLED, GROUPS, TICK_FIELD

Columns = dict[str, np.ndarray]


def n_rows(cols: Columns) -> int:
    return len(next(iter(cols.values()))) if cols else 0


def concat(parts: Iterable[Columns]) -> Columns:
    parts = [p for p in parts if n_rows(p)]
    if not parts:
        return {}
    if len(parts) == 1:
        return parts[0]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def select(cols: Columns, mask: np.ndarray | slice) -> Columns:
    return {k: v[mask] for k, v in cols.items()}


class TickRows:
    """One side's rows (every record field, typed), from its entities' blocks.

    Parameters
    ----------
    role : ``"master"`` or ``"slave"``.
    present : the entities the recording has (all, for a run being recorded); an entity it
        lacks is filled from the others where :data:`FILLED` says how, else it is an error.
    """

    def __init__(self, role: str, present: set[str] | None = None):
        self.role = role
        groups = GROUPS[role]
        self.groups = [g for g in groups if present is None or g.path in present]
        lacking = [g.path for g in groups if g not in self.groups and g.path not in FILLED]
        if lacking:
            raise ValueError(f"recording has no {lacking[0]}")
        self.filled = [g.path for g in groups if g not in self.groups]
        self._blocks: dict[str, deque[tuple[np.ndarray, np.ndarray]]] = {g.path: deque() for g in self.groups}
        self._names: dict[str, tuple[str, ...]] = {g.path: g.fields for g in self.groups}
        self.last_tick = -1           #: the newest tick given back
        #: ticks that some of the side's entities had and others not (left out)
        self.incomplete = 0

    def owns(self, path: str) -> bool:
        return path in self._blocks

    def names(self, path: str, names: Iterable[str]) -> None:
        self._names[path] = tuple(names)

    def add(self, path: str, values: np.ndarray, tick: np.ndarray) -> None:
        if len(values):
            self._blocks[path].append((np.asarray(tick, dtype=np.int64), np.asarray(values, dtype=np.float64)))

    def take(self, *, final: bool = False) -> Columns:
        """The rows every entity has, up to the newest tick they all reached (``final``: every row
        left).  A tick that only some entities have — a process killed between the blocks of
        one flush — is left out and counted in :attr:`incomplete`."""
        if not final and any(not b for b in self._blocks.values()):
            return {}
        if final:
            hi = max((b[-1][0][-1] for b in self._blocks.values() if b), default=self.last_tick)
        else:
            hi = min(b[-1][0][-1] for b in self._blocks.values())
        if hi <= self.last_tick:
            return {}
        taken = {g.path: self._take(g.path, hi) for g in self.groups}
        tick = taken[self.groups[0].path][0]
        if any(not np.array_equal(t, tick) for t, _ in taken.values()):
            # a process killed between the blocks of one flush: the ticks only some entities have
            tick = reduce(np.intersect1d, (t for t, _ in taken.values()))
            union = reduce(np.union1d, (t for t, _ in taken.values()))
            self.incomplete += len(union) - len(tick)
            taken = {p: (tick, v[np.isin(t, tick)]) for p, (t, v) in taken.items()}
        cols: Columns = {}
        for g in self.groups:
            cols.update(typed_columns(taken[g.path][1], self._names[g.path]))
        for path in self.filled:
            cols.update(FILLED[path](cols))
        cols[TICK_FIELD[self.role]] = tick
        self.last_tick = int(hi)
        return {f: cols[f] for f in FIELDS[self.role]}

    def _take(self, path: str, hi: int) -> tuple[np.ndarray, np.ndarray]:
        blocks, ticks, values = self._blocks[path], [], []
        while blocks and blocks[0][0][0] <= hi:
            t, v = blocks.popleft()
            k = int(np.searchsorted(t, hi, side="right"))
            if k < len(t):                        # the rest waits for the other entities
                blocks.appendleft((t[k:], v[k:]))
                t, v = t[:k], v[:k]
            ticks.append(t)
            values.append(v)
        width = len(self._names[path])
        return (np.concatenate(ticks) if ticks else np.empty(0, np.int64),
                np.concatenate(values) if values else np.empty((0, width)))


class Keyed:
    """Rows kept by an increasing integer key (a slot, a tick) until :meth:`drop_below`."""

    def __init__(self) -> None:
        self.key = np.empty(0, dtype=np.int64)
        self.cols: Columns = {}

    def extend(self, key: np.ndarray, cols: Columns) -> None:
        if len(key):
            self.key = np.concatenate([self.key, np.asarray(key, dtype=np.int64)])
            self.cols = concat([self.cols, cols]) if self.cols else dict(cols)

    def lookup(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(found, index into the kept rows) for each key."""
        i = np.searchsorted(self.key, keys)
        i_ok = np.minimum(i, max(len(self.key) - 1, 0))
        found = (i < len(self.key)) & (self.key[i_ok] == keys) if len(self.key) else np.zeros(len(keys), bool)
        return found, i_ok

    def drop_below(self, k: int) -> None:
        cut = int(np.searchsorted(self.key, k))
        if cut:
            self.key = self.key[cut:]
            self.cols = select(self.cols, slice(cut, None))


class Fifo:
    """Rows waiting, in order, for what they need: taken from the front once it has come."""

    def __init__(self) -> None:
        self.rows: Columns = {}

    def extend(self, cols: Columns) -> None:
        self.rows = concat([self.rows, cols]) if self.rows else dict(cols)

    def take_while(self, ready: np.ndarray) -> Columns:
        """The leading rows for which ``ready`` (over every row waiting) holds."""
        k = len(ready) if ready.all() else int(np.argmin(ready))
        out, self.rows = select(self.rows, slice(0, k)), select(self.rows, slice(k, None))
        return out

    def __len__(self) -> int:
        return n_rows(self.rows)
