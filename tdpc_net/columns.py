"""Per-tick records as typed columns: which columns are integers and booleans follows from
the records' declarations (:class:`tdpc_net.master.MasterTick`, :class:`tdpc_net.slave.SlaveTick`,
:class:`RelayMessage`), not from a list kept beside them.

A run's records travel as float tables (the simulator's rows, a recording's
blocks); :func:`typed_columns` gives each column back its declared type.
"""

from __future__ import annotations

from itertools import chain
from typing import NamedTuple, get_type_hints

import numpy as np

from .master import MasterTick
from .slave import SlaveTick


class RelayMessage(NamedTuple):
    """What the relay records of every message it delivered (``/relay/<dir>/message``)."""

    seq: int          #: the sender's sequence number
    corrupt: bool     #: the relay flipped payload bits (the profile's ``corrupt_pct``)


def _kinds(*records: type) -> dict[str, type]:
    kinds: dict[str, type] = {}
    for record in records:
        for name, kind in get_type_hints(record).items():
            if kinds.setdefault(name, kind) is not kind:
                raise TypeError(f"{name} is {kinds[name].__name__} in one record, {kind.__name__} in another")
    return kinds


#: field name → declared type, over every per-tick record
KINDS = _kinds(MasterTick, SlaveTick, RelayMessage)
INT_FIELDS = frozenset(n for n, k in KINDS.items() if k is int)
BOOL_FIELDS = frozenset(n for n, k in KINDS.items() if k is bool)


def typed_columns(table: np.ndarray, names: tuple[str, ...] | list[str]) -> dict[str, np.ndarray]:
    """Columns of a float table (rows × fields), integer and boolean fields restored."""
    cols = {}
    for i, name in enumerate(names):
        col = table[:, i]
        if name in INT_FIELDS:
            col = np.rint(col).astype(np.int64)
        elif name in BOOL_FIELDS:
            col = col != 0
        cols[name] = col
    return cols


def records_to_columns(rows: list[tuple], names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Per-tick records (NamedTuples) as one typed column per field."""
    # one pass over the values, not a sequence of sequences to inspect: half np.array's time
    table = np.fromiter(chain.from_iterable(rows), dtype=float, count=len(rows) * len(names))
    return typed_columns(table.reshape(len(rows), len(names)), names)
