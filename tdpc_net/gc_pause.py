"""Pause Python's cyclic garbage collector around a tick loop.

A tick loop allocates a few small records per tick and no reference cycles;
reference counting frees everything.  Left on, the cyclic collector re-scans
the growing record lists: ~15 % of a 1 kHz offline run, and pauses of several
milliseconds that cost a real-time loop its deadlines.
"""

from __future__ import annotations

import gc
from contextlib import contextmanager
from typing import Iterator


@contextmanager
def paused_gc(*, collect_first: bool = False) -> Iterator[None]:
    """Disable the collector inside the block; optionally collect once before.

    A real-time process collects first (its set-up garbage goes before the
    first deadline); the offline simulator does not (a full collection can take
    longer than a whole 10 ms run).
    """
    was_enabled = gc.isenabled()
    if collect_first:
        gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
