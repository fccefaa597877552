"""The recording spool: frames written by a loop, read back (also while being written)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from tdpc_net.io import readback, rerun_writer, spool


def _write(path, blocks=3, rows=4):
    w = spool.SpoolWriter(path)
    w.names("/a", ["x_m", "flag"])
    w.document("/doc", '{"k": 1}')
    for b in range(blocks):
        tick = np.arange(b * rows, (b + 1) * rows)
        w.queue("/a", np.column_stack([tick * 0.5, tick % 2]), tick=tick, time_ns=tick * 1_000_000)
    return w


def test_frames_round_trip_and_blocks_of_an_entity_are_joined(tmp_path):
    w = _write(tmp_path / "s.spool")
    assert len(w.pending) == 3 and w.n_blocks == 0        # blocks wait for the loop's idle time
    assert w.pump() and w.n_blocks == 1
    w.close()
    assert w.n_blocks == 3 and w.n_rows == 12
    frames = spool.SpoolReader(w.path).read_new()
    assert [f["k"] for f in frames] == ["names", "doc", "block", "block", "block"]
    built = readback.RecordedBuilder("r")
    spool.replay(frames, built)
    rec = built.build()
    a = rec.series["/a"]
    np.testing.assert_array_equal(a["@tick"], np.arange(12))
    np.testing.assert_array_equal(a["x_m"], np.arange(12) * 0.5)
    np.testing.assert_array_equal(a["@time_ns"], np.arange(12) * 1_000_000)
    assert rec.json("/doc") == {"k": 1}

    class Count:
        def __init__(self):
            self.queued = []

        def names(self, *a):
            pass

        def document(self, *a):
            pass

        def queue(self, path, values, **lines):
            self.queued.append((path, len(values), sorted(lines)))
    c = Count()
    spool.replay(frames, c)
    assert c.queued == [("/a", 12, ["tick", "time_ns"])]    # one send for the three blocks


def test_a_reader_takes_complete_frames_only_and_resumes(tmp_path):
    path = tmp_path / "s.spool"
    w = _write(path, blocks=2)
    w.drain()
    data = path.read_bytes()
    part = tmp_path / "tail.spool"
    r = spool.SpoolReader(part)
    assert r.read_new() == []                              # not there yet
    part.write_bytes(data[:5])
    assert r.read_new() == []                              # not even the magic
    part.write_bytes(data[:-7])                            # the last frame cut short
    got = r.read_new()
    assert [f["k"] for f in got] == ["names", "doc", "block"]
    part.write_bytes(data)
    assert [f["k"] for f in r.read_new()] == ["block"]
    assert r.read_new() == [] and r.n_frames == 4
    w.close()


def test_bad_spools_are_clear_errors(tmp_path):
    bad = tmp_path / "bad.spool"
    bad.write_bytes(b"NOTASPOOL-----")
    r = spool.SpoolReader(bad)
    assert r.read_new() == [] and "bad.spool: not a tdpc-net spool" in r.error
    # a corrupt frame in the middle: what came before is kept, nothing after is trusted
    good = tmp_path / "good.spool"
    _write(good, blocks=1).close()
    corrupt = tmp_path / "corrupt.spool"
    data = good.read_bytes()
    corrupt.write_bytes(data + (3).to_bytes(4, "big") + b"\xc1\xc1\xc1" + data[len(spool.MAGIC):])
    r = spool.SpoolReader(corrupt)
    assert [f["k"] for f in r.read_new()] == ["names", "doc", "block"]
    assert re.search(rf"corrupt\.spool: corrupt frame at byte {len(data)}", r.error)
    assert r.read_new() == []
    with pytest.raises(ValueError, match="unknown kind 'x'"):
        list(spool.blocks([{"k": "x"}]))


def test_a_spool_becomes_a_verified_rrd(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    w = _write(tmp_path / "s.spool")
    w.close()
    rrd = tmp_path / "s.rrd"
    rerun_writer.spool_to_rrd(w.path, rrd, recording_id="spool-test")
    p = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(rrd)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    back = readback.read(rrd)
    assert back.recording_id == "spool-test"
    np.testing.assert_array_equal(back.series["/a"]["flag"], np.arange(12) % 2)


def test_frames_that_decode_but_are_not_spool_frames_stop_the_reading(tmp_path):
    import msgpack

    def frame(obj) -> bytes:
        payload = msgpack.packb(obj, use_bin_type=True)
        return len(payload).to_bytes(4, "big") + payload

    good = {"k": "doc", "path": "/d", "text": "{}"}
    for bad, why in [({"k": "blobk"}, "unknown kind 'blobk'"),
                     ({"k": "block", "path": "/a", "rows": 3, "cols": 2, "v": b"\0" * 40}, "block of 3×2 with 40"),
                     ({"k": "block", "path": "/a", "rows": 1, "cols": 1, "v": b"\0" * 8, "tick": b"\0" * 4},
                      "timeline tick is not 1 int64"),
                     ({"k": "names", "path": "/a"}, "names must be list"),
                     ([1, 2], "a list, not a map")]:
        path = tmp_path / "x.spool"
        path.write_bytes(spool.MAGIC + frame(good) + frame(bad) + frame(good))
        r = spool.SpoolReader(path)
        assert r.read_new() == [good] and why in r.error, (bad, r.error)


def test_a_cut_tail_is_reported_when_the_writer_is_done(tmp_path):
    w = _write(tmp_path / "s.spool", blocks=1)
    w.close()
    data = w.path.read_bytes()
    w.path.write_bytes(data[:-5])
    r = spool.SpoolReader(w.path)
    assert [f["k"] for f in r.read_new()] == ["names", "doc"] and r.error is None   # may still come
    r.finish()
    assert "bytes of an incomplete frame at the end" in r.error
    empty = spool.SpoolReader(tmp_path / "never-written.spool")
    empty.finish()
    assert empty.error is None
