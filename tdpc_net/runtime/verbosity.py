"""``-v``/``-q`` on every command, through :mod:`logging`; Zenoh's own log from ``RUST_LOG``.

Results go to stdout; everything else — progress, what a run is doing, warnings,
errors — goes through the ``tdpc_net`` loggers to stderr.  ``-q`` keeps warnings
and errors, ``-v`` adds debug messages.  An INFO line is printed as it is (tests
and users read lines such as ``master pid 123 on tcp/…``); a warning or an error
is prefixed ``tdpc-net: warning:`` / ``tdpc-net: error:``.
"""

from __future__ import annotations

import argparse
import logging
import sys

#: the level each count of -v/-q gives
QUIET, NORMAL, VERBOSE = logging.WARNING, logging.INFO, logging.DEBUG
#: Zenoh's log level when RUST_LOG does not say
ZENOH_DEFAULT_LOG = "error"
_zenoh_log_started = False


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage()
        if record.levelno >= logging.WARNING:
            text = f"tdpc-net: {record.levelname.lower()}: {text}"
        if record.exc_info:
            text += "\n" + self.formatException(record.exc_info)
        return text


def add_args(p: argparse.ArgumentParser) -> None:
    """``-v``/``--verbose`` and ``-q``/``--quiet`` (exclusive)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("-v", "--verbose", action="store_const", dest="log_level", const=VERBOSE,
                   default=NORMAL, help="also print debug messages")
    g.add_argument("-q", "--quiet", action="store_const", dest="log_level", const=QUIET,
                   help="print only warnings and errors (and the results)")


def configure(level: int) -> None:
    """Send the ``tdpc_net`` loggers to stderr at ``level`` (replacing any earlier set-up)."""
    root = logging.getLogger("tdpc_net")
    for h in list(root.handlers):
        root.removeHandler(h)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Formatter())
    root.addHandler(handler)
    root.setLevel(level)
    root.propagate = False


def argv(level: int) -> list[str]:
    """The flag that gives a child process the same verbosity."""
    return {QUIET: ["-q"], VERBOSE: ["-v"]}.get(level, [])


def start_zenoh_log() -> None:
    """Zenoh's (Rust) log to stderr at ``RUST_LOG``'s level, else errors only; once per process.

    Zenoh's logger writes to the process's file descriptor 1, and stdout is for
    results (``--json``: exactly one object).  So descriptor 1 becomes a copy of
    stderr, and Python's ``sys.stdout`` goes on writing to the original stdout
    through a duplicate of it.  Children started afterwards are given their
    stdout explicitly (the launcher's go to its stderr).
    """
    global _zenoh_log_started
    if _zenoh_log_started:
        return
    import io
    import os

    import zenoh
    sys.stdout.flush()
    results = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = io.TextIOWrapper(io.FileIO(results, "w"), encoding=sys.stdout.encoding,
                                  errors=sys.stdout.errors, line_buffering=bool(sys.stdout.line_buffering))
    zenoh.init_log_from_env_or(ZENOH_DEFAULT_LOG)
    _zenoh_log_started = True
