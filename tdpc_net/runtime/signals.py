"""SIGINT and SIGTERM as a stop event: a process ends at its next tick, records and reports."""

from __future__ import annotations

import signal
import threading


def install_stop_handlers(stop: threading.Event) -> None:
    """SIGINT and SIGTERM set ``stop``; the loop ends at its next tick."""
    def handler(signum, frame):
        stop.set()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
