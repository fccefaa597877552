"""Append-only spool of recording blocks: what a real-time loop writes instead of calling Rerun.

A ``send_columns`` of the Rerun SDK from a paced 1 kHz loop costs a large part
of a tick, and at the 99th percentile more than one (cold caches after every
sleep, Python-side archetype building; ``tdpc-net bench`` measures it,
``recording_cost.rerun_send_in_paced_loop_us``, docs/runtime.md "Performance"),
which cost a 1 kHz process its deadlines.  So the processes write blocks here —
one ``msgpack`` frame per block of raw float64 columns, flushed to the OS at
once (``spool_write_us_per_sample`` of the same bench) — and a
process that is not paced (the launcher, or the process itself after its run)
turns the spool into the Rerun recording (:func:`replay`).

File: the magic ``TDPCSPL1``, then frames ``<u32 big-endian length><msgpack map>``:

* ``{"k": "names", "path", "names"}`` — series names of an entity;
* ``{"k": "doc", "path", "text"}`` — a static text document;
* ``{"k": "block", "path", "rows", "cols", "v", "tick", "slot", "time_ns", "wall_ns"}`` —
  ``v`` the row-major float64 values, the timelines int64 bytes or nil.

A reader takes complete frames only, so a writer killed mid-frame loses that
frame and nothing before it.  A corrupt frame ends the reading of that spool:
what came before it is kept, and the reader's ``error`` says where.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Iterator

import msgpack
import numpy as np

if TYPE_CHECKING:
    from .recorder import Recorder

MAGIC = b"TDPCSPL1"
_TIMELINES = ("tick", "slot", "time_ns", "wall_ns")


def _i64(a: np.ndarray | None) -> bytes | None:
    return None if a is None else np.ascontiguousarray(a, dtype=np.int64).tobytes()


class SpoolWriter:
    """A :class:`tdpc_net.io.recorder.Recorder` onto a spool file.

    Blocks are queued and written one per :meth:`pump` (the caller's idle time);
    names and documents are written at once.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._f = open(self.path, "wb")
        self._f.write(MAGIC)
        self._f.flush()
        self.pending: deque[tuple] = deque()
        self.n_blocks = 0
        self.n_rows = 0
        self._named: set[str] = set()
        self._pack = msgpack.Packer(use_bin_type=True).pack

    def _write(self, obj: dict[str, Any]) -> None:
        payload = self._pack(obj)
        self._f.write(len(payload).to_bytes(4, "big") + payload)
        self._f.flush()                    # to the OS: a SIGKILL loses nothing written

    def names(self, path: str, names: Iterable[str]) -> None:
        if path not in self._named:
            self._write({"k": "names", "path": path, "names": list(names)})
            self._named.add(path)

    def document(self, path: str, text: str, *, markdown: bool = False) -> None:
        self._write({"k": "doc", "path": path, "text": text})       # a spool's documents are JSON

    def queue(self, path: str, values: np.ndarray, *, tick: np.ndarray | None = None,
              slot: np.ndarray | None = None, time_ns: np.ndarray | None = None,
              wall_ns: np.ndarray | None = None) -> None:
        if len(values):
            self.pending.append((path, values, tick, slot, time_ns, wall_ns))

    def pump(self) -> bool:
        if not self.pending:
            return False
        path, values, tick, slot, time_ns, wall_ns = self.pending.popleft()
        v = np.ascontiguousarray(values, dtype=np.float64)
        self._write({"k": "block", "path": path, "rows": v.shape[0], "cols": v.shape[1], "v": v.tobytes(),
                     "tick": _i64(tick), "slot": _i64(slot), "time_ns": _i64(time_ns), "wall_ns": _i64(wall_ns)})
        self.n_blocks += 1
        self.n_rows += v.shape[0]
        return True

    def drain(self) -> None:
        while self.pump():
            pass

    def close(self) -> None:
        self.drain()
        self._f.close()


class SpoolReader:
    """Complete frames of a spool, as they appear (a file still being written can be tailed)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._offset = 0
        self._buf = b""
        self._magic_ok = False
        self.n_frames = 0
        #: why reading stopped (bad magic, corrupt frame), or None
        self.error: str | None = None

    def read_new(self, max_bytes: int = -1) -> list[dict[str, Any]]:
        """Frames completed since the last call (none if the file does not exist yet, or after an error);
        ``max_bytes``: read at most that much of the file this time (a long spool in parts)."""
        if self.error is not None:
            return []
        try:
            with open(self.path, "rb") as f:
                f.seek(self._offset)
                data = f.read(max_bytes)
        except FileNotFoundError:
            return []
        self._offset += len(data)
        buf = self._buf + data
        pos = 0
        if not self._magic_ok:
            if len(buf) < len(MAGIC):
                self._buf = buf
                return []
            if buf[:len(MAGIC)] != MAGIC:
                self.error = f"{self.path}: not a tdpc-net spool (starts {buf[:len(MAGIC)]!r})"
                return []
            pos = len(MAGIC)
            self._magic_ok = True
        frames = []
        while len(buf) - pos >= 4:
            n = int.from_bytes(buf[pos:pos + 4], "big")
            if len(buf) - pos - 4 < n:
                break
            try:
                frame = msgpack.unpackb(buf[pos + 4:pos + 4 + n], raw=False)
                check_frame(frame)
            except (ValueError, TypeError, msgpack.ExtraData) as exc:
                self.error = f"{self.path}: corrupt frame at byte {self._offset - len(buf) + pos}: {exc}"
                break
            frames.append(frame)
            pos += 4 + n
        self._buf = buf[pos:]
        self.n_frames += len(frames)
        return frames

    def finish(self) -> None:
        """The writer is done: bytes left over are a cut or corrupt frame (``error`` says so)."""
        if self.error is not None:
            return
        if not self._magic_ok and self._offset:
            self.error = f"{self.path}: {self._offset} bytes, no complete spool header"
        elif self._buf:
            self.error = (f"{self.path}: {len(self._buf)} bytes of an incomplete frame at the end "
                          "(the writer stopped mid-frame, or a length is corrupt)")


_KEYS: dict[str, dict[str, type]] = {"names": {"path": str, "names": list}, "doc": {"path": str, "text": str},
         "block": {"path": str, "rows": int, "cols": int, "v": bytes}}


def check_frame(frame: Any) -> None:
    """Raise ValueError unless ``frame`` is a well-formed spool frame."""
    if not isinstance(frame, dict):
        raise ValueError(f"a {type(frame).__name__}, not a map")
    kind = frame.get("k")
    if kind not in _KEYS:
        raise ValueError(f"unknown kind {kind!r}")
    for key, typ in _KEYS[kind].items():
        if not isinstance(frame.get(key), typ):
            raise ValueError(f"{kind} frame: {key} must be {typ.__name__}, got {frame.get(key)!r:.40}")
    if kind == "block":
        rows, cols = frame["rows"], frame["cols"]
        if rows < 0 or cols < 1 or len(frame["v"]) != rows * cols * 8:
            raise ValueError(f"block of {rows}×{cols} with {len(frame['v'])} bytes of values")
        for t in _TIMELINES:
            if frame.get(t) is not None and (not isinstance(frame[t], bytes) or len(frame[t]) != rows * 8):
                raise ValueError(f"block of {rows} rows: timeline {t} is not {rows} int64")


def blocks(frames: Iterable[dict[str, Any]]) -> Iterator[tuple[str, Any]]:
    """Frames as ``("names", (path, names))``, ``("doc", (path, text))`` or
    ``("block", (path, values, timelines))`` with numpy arrays."""
    for fr in frames:
        k = fr.get("k")
        if k == "names":
            yield "names", (fr["path"], list(fr["names"]))
        elif k == "doc":
            yield "doc", (fr["path"], fr["text"])
        elif k == "block":
            values = np.frombuffer(fr["v"], dtype=np.float64).reshape(fr["rows"], fr["cols"])
            lines = {t: (None if fr[t] is None else np.frombuffer(fr[t], dtype=np.int64)) for t in _TIMELINES}
            yield "block", (fr["path"], values, lines)
        else:
            raise ValueError(f"spool frame of unknown kind {k!r}")


def replay(frames: Iterable[dict[str, Any]], recorder: Recorder) -> None:
    """Re-issue spool frames on a recorder (e.g. :class:`tdpc_net.io.rerun_writer.RerunRecorder`).

    The blocks of one entity are joined into one (in order), so that a batch of
    frames costs the recorder one block per entity.
    """
    joined: dict[str, tuple[list[np.ndarray], dict[str, list[np.ndarray]]]] = {}
    for kind, item in blocks(frames):
        if kind == "names":
            recorder.names(*item)
        elif kind == "doc":
            recorder.document(*item)
        else:
            path, values, lines = item
            present = {k: v for k, v in lines.items() if v is not None}
            if path in joined and set(joined[path][1]) != set(present):
                _queue(recorder, path, *joined.pop(path))
            vals, tl = joined.setdefault(path, ([], {k: [] for k in present}))
            vals.append(values)
            for k, v in present.items():
                tl[k].append(v)
    for path, (vals, tl) in joined.items():
        _queue(recorder, path, vals, tl)


def _queue(recorder: Recorder, path: str, vals: list[np.ndarray], tl: dict[str, list[np.ndarray]]) -> None:
    recorder.queue(path, np.concatenate(vals), **{k: np.concatenate(v) for k, v in tl.items()})
