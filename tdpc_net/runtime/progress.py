"""One progress line on stderr that fits the terminal (``soak``, ``compare --realtime``).

On a terminal the line is rewritten in place (``\\r`` and erase-to-end) and cut
to one column less than the terminal's width, so that it never wraps — a
wrapped line would leave a new line on the screen at every update.  Off a
terminal it is a plain log line, at most every ``plain_every_s`` seconds.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from typing import TextIO

log = logging.getLogger("tdpc_net.progress")


def terminal_columns(stream: TextIO, fallback: int = 80) -> int:
    """The width of the terminal ``stream`` writes to (``COLUMNS`` first), else ``fallback``."""
    try:
        env = int(os.environ.get("COLUMNS", ""))
        if env > 0:
            return env
    except ValueError:
        pass
    try:
        return os.get_terminal_size(stream.fileno()).columns or fallback
    except (OSError, ValueError, AttributeError):
        return fallback


def fit(text: str, columns: int) -> str:
    """``text`` cut to ``columns − 1`` characters, the cut marked with ``…``."""
    width = max(columns - 1, 1)
    return text if len(text) <= width else text[:width - 1] + "…"


class ProgressLine:
    """The line; :meth:`show` as often as there is news, :meth:`clear` before other output."""

    def __init__(self, *, stream: TextIO | None = None, plain_every_s: float = 30.0, enabled: bool = True):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.enabled = enabled
        self.plain_every_s = plain_every_s
        self._next_plain = time.monotonic() + plain_every_s
        self._shown = False

    def due(self) -> bool:
        """Whether a :meth:`show` now would print (always on a terminal)."""
        return self.enabled and (self.tty or time.monotonic() >= self._next_plain)

    def show(self, text: str) -> None:
        if not self.due():
            return
        if self.tty:
            self.stream.write("\r\x1b[K" + fit(text, terminal_columns(self.stream)))
            self.stream.flush()
            self._shown = True
        else:
            log.info(text)
            self._next_plain = time.monotonic() + self.plain_every_s

    def clear(self) -> None:
        if self._shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._shown = False
