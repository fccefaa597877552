"""The recorder interface: where a run's series, documents and events go, one signature for every writer.

A recorder takes the names of an entity's series once, static text documents,
and blocks of rows (rows × series) with their timelines, queued by the caller
and written one block per :meth:`Recorder.pump` in the caller's idle time.  A
:class:`RunRecorder` also takes what a whole run's recording holds beside: its
name, its properties and its events.

The implementations: :class:`tdpc_net.io.rerun_writer.RerunRecorder` (the
Rerun SDK), :class:`tdpc_net.io.spool.SpoolWriter` (the paced loops' block
files), :class:`tdpc_net.io.readback.RecordedBuilder` (in memory),
:class:`tdpc_net.io.rerun_writer.Tee` (several as one),
:class:`tdpc_net.analysis.run_summary.RunSummary` (the summary as the records
stream in), :class:`tdpc_net.analysis.report.Static` and
:class:`tdpc_net.runtime.collector.LiveFigures`.  The type checker holds each
to these signatures (docs/architecture.md, "Types").
"""

from __future__ import annotations

from typing import Any, Iterable, Protocol

import numpy as np


class Recorder(Protocol):
    """Series names, documents and blocks of rows, written a block per :meth:`pump`."""

    def names(self, path: str, names: Iterable[str]) -> None:
        """The series names of the entity at ``path`` (static, once; later calls are ignored)."""

    def document(self, path: str, text: str, *, markdown: bool = False) -> None:
        """A static text at ``path`` (JSON of a scenario, a report, a summary; Markdown with ``markdown``)."""

    def queue(self, path: str, values: np.ndarray, *, tick: np.ndarray | None = None,
              slot: np.ndarray | None = None, time_ns: np.ndarray | None = None,
              wall_ns: np.ndarray | None = None) -> None:
        """Queue one block: ``values`` (rows × series) with the timelines it has."""

    def pump(self) -> bool:
        """Write one queued block; False when nothing was queued."""

    def drain(self) -> None:
        """Write every queued block."""


class RunRecorder(Recorder, Protocol):
    """A whole run's recording: also its name, its properties and its events."""

    def name(self, text: str) -> None:
        """The recording's name, which the viewer shows."""

    def properties(self, name: str, values: dict[str, Any]) -> None:
        """Recording properties under ``name`` (strings and numbers)."""

    def event(self, text: str, *, level: str, time_ns: int, wall_ns: int | None = None) -> None:
        """One event on the run's events entity at a point of the ``time`` (and ``wall``) timeline."""


class NullRecorder:
    """A :class:`RunRecorder` that keeps nothing: the base of those that keep only a part of a run."""

    def names(self, path: str, names: Iterable[str]) -> None:
        pass

    def document(self, path: str, text: str, *, markdown: bool = False) -> None:
        pass

    def queue(self, path: str, values: np.ndarray, *, tick: np.ndarray | None = None,
              slot: np.ndarray | None = None, time_ns: np.ndarray | None = None,
              wall_ns: np.ndarray | None = None) -> None:
        pass

    def pump(self) -> bool:
        return False

    def drain(self) -> None:
        pass

    def name(self, text: str) -> None:
        pass

    def properties(self, name: str, values: dict[str, Any]) -> None:
        pass

    def event(self, text: str, *, level: str, time_ns: int, wall_ns: int | None = None) -> None:
        pass
