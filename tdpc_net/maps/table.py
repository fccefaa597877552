"""A map's table: one row per cell — its axes' values, controller, profile, seed and metrics — as CSV
and as Parquet, the command and the scenario that made it in the Parquet file's metadata."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any, Sequence

#: the Parquet metadata keys (bytes, as Parquet has them)
COMMAND_KEY, SCENARIO_KEY = b"tdpc_net.command", b"tdpc_net.scenario"


def columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Every key of the rows, in the order they first appear."""
    out: dict[str, None] = {}
    for r in rows:
        out.update(dict.fromkeys(r))
    return list(out)


def write(rows: Sequence[dict[str, Any]], folder: Path, *, command: str, scenario: dict[str, Any]) -> tuple[Path, Path]:
    """``<folder>/cells.csv`` and ``<folder>/cells.parquet``; returns their paths."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = columns(rows)
    csv_path, parquet_path = folder / "cells.csv", folder / "cells.parquet"
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=names)
        w.writeheader()
        w.writerows(rows)
    table = pa.Table.from_pylist([{k: r.get(k) for k in names} for r in rows])
    meta = {COMMAND_KEY: command.encode(), SCENARIO_KEY: json.dumps(scenario, sort_keys=True).encode()}
    pq.write_table(table.replace_schema_metadata(meta), parquet_path)
    return csv_path, parquet_path


def read_metadata(parquet_path: Path) -> dict[str, Any]:
    """The command and the scenario a map's Parquet table was made by."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(parquet_path).metadata or {}
    return {"command": meta[COMMAND_KEY].decode(), "scenario": json.loads(meta[SCENARIO_KEY])}
