"""The finished cells of a map, one JSON file each in ``<out>/cells/``, by the cell's key.

A cell's metrics are JSON as Python writes it (NaN and infinities included, read back
as floats).  A cell is written once it has run (to a temporary name, then renamed: a file there
is whole), so a map stopped at any moment — Ctrl-C, a killed worker — keeps every
cell it finished, and the next run of the same map takes them instead of running them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


class CellCache:
    """The cells of a map folder; ``get`` a finished one, ``put`` one that has just run."""

    def __init__(self, folder: Path):
        self.folder = folder / "cells"
        self.folder.mkdir(parents=True, exist_ok=True)

    def _path(self, key: str) -> Path:
        return self.folder / f"{key}.json"

    def get(self, key: str) -> dict[str, Any] | None:
        """The cell's metrics, or None if it has not finished (or its file is not a cell's)."""
        try:
            data = json.loads(self._path(key).read_text(encoding="utf-8"))
        except (FileNotFoundError, json.JSONDecodeError):
            return None
        return data if isinstance(data, dict) else None

    def put(self, key: str, metrics: dict[str, Any]) -> None:
        path = self._path(key)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        # in the metrics' own order: a table of cached cells has the columns of one run afresh
        tmp.write_text(json.dumps(metrics), encoding="utf-8")
        os.replace(tmp, path)
