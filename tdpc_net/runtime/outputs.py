"""Output paths, checked before a run starts (``--save``, ``--report``, ``--out``, ``--save-dir``, …).

A run that could not write its recording or its report has lost the one thing it
was for, so every command checks its output paths first: a missing parent folder
is created, and a path that cannot be written stops the command with exit status
2 and a one-line message naming the flag and the path (README, "Exit status").
Writability is probed by creating and removing a file, since permission bits say
nothing for root or for file systems such as ``/proc``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


class OutputPathError(ValueError):
    """An output path cannot be created or written."""


def _make_folder(folder: Path, flag: str, path: Path) -> None:
    if folder.exists() and not folder.is_dir():
        raise OutputPathError(f"{flag} {path}: {folder} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(f"{flag} {path}: cannot create the folder {folder}: "
                              f"{exc.strerror or exc}") from None
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".tdpc-net-probe-")
    except OSError as exc:
        raise OutputPathError(f"{flag} {path}: cannot write in {folder}: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(probe)


def output_file(path: Path | str, flag: str) -> Path:
    """``path`` as a file the command will write; its folder is created if missing."""
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{flag} {path}: is a folder, expected a file name")
    _make_folder(path.parent if str(path.parent) else Path("."), flag, path)
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(f"{flag} {path}: the file exists and cannot be written")
    return path


def output_folder(path: Path | str, flag: str) -> Path:
    """``path`` as a folder the command will write into; created if missing."""
    path = Path(path)
    _make_folder(path, flag, path)
    return path
