"""Reading text and TOML files with errors that name the file (scenarios, profiles, traces)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


def read_text(path: Path, error: type[Exception], what: str, prefix: str | None = None) -> str:
    """The file's UTF-8 text; unreadable or non-UTF-8 raises ``error`` starting with ``prefix``."""
    prefix = str(path) if prefix is None else prefix
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"{prefix}: cannot read {what}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise error(f"{prefix}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def read_toml(path: Path, error: type[Exception], what: str) -> dict[str, Any]:
    """Parse ``path``; unreadable, non-UTF-8 or invalid TOML raises ``error`` naming the file."""
    text = read_text(path, error, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None
