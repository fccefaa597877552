"""Hostile and broken input on a running demo's keys, and runs that must not see each other.

A foreign Zenoh peer connects to the run's three processes and publishes what
a broken or malicious peer would, on every key of the session, at ten times
the tick rate.  Nothing may crash, no non-finite value may reach a control
state, passivity must hold, and every rejected frame must be counted by its
reason in the reports that the recording carries.
"""

from __future__ import annotations

import pytest
import json
import math
import os
import re
import subprocess
import threading
import time
import zlib

import msgpack
import numpy as np

from tdpc_net import wire
from tdpc_net.messages import BackwardPacket, ForwardPacket
from tdpc_net.analysis.verdict import Bounds
from realrun import verified

pytestmark = pytest.mark.realtime      # real processes over real Zenoh (tests/conftest.py)


def frame(items: list) -> bytes:
    payload = msgpack.packb(items, use_bin_type=True)
    return payload + zlib.crc32(payload).to_bytes(4, "big")


def foreign_peer(endpoints: list[str]):
    import zenoh
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    conf.insert_json5("connect/endpoints", json.dumps(endpoints))
    return zenoh.open(conf)


def matched(pubs, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not all(p.matching_status.matching for p in pubs):      # a condition, not a sleep
        assert time.monotonic() < deadline, "the run's subscribers never matched"
        threading.Event().wait(0.01)


def hostile_frames(session: str, rng: np.random.Generator) -> list[tuple[str, str | None, bytes]]:
    """(reason it must be rejected for, kind or None for any key, frame)."""
    now = time.time_ns()
    fwd, bwd = ForwardPacket(1, 0.1, 0.0), BackwardPacket(5, 0.1, 0.0, 4, 0.0, 0.0, 0.0)
    good = wire.encode("fwd", session, 0, now, fwd, src=1)
    out: list[tuple[str, str | None, bytes]] = [
        *(("crc", None, bytes(rng.integers(0, 256, int(rng.integers(5, 60)), dtype=np.uint8))) for _ in range(4)),
        ("crc", "fwd", good[: len(good) // 2]), ("crc", "fwd", good[:-1]),          # truncated
        ("too short", None, b""), ("too short", None, b"\x93"),
        ("not msgpack", None, b"\xc1" + zlib.crc32(b"\xc1").to_bytes(4, "big")),
        ("not a frame", None, frame(["fwd", 3, session])),
        ("unknown kind", None, frame(["xyz", 3, session, 0, 0, now])),
        ("version", "fwd", frame(["fwd", 2, session, 0, 0, now, 1, 0.1, 0.0])),
        ("version", "bwd", frame(["bwd", 99, session, 0, 0, now, 5, 0.1, 0.0, 4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])),
        ("session", "fwd", wire.encode("fwd", "another-run", 0, now, fwd)),
        ("session", "bwd", wire.encode("bwd", session + "x", 0, now, bwd)),
        ("not finite", "fwd", wire.encode("fwd", session, 0, now, ForwardPacket(5, math.nan, 0.0))),
        ("not finite", "fwd", wire.encode("fwd", session, 0, now, ForwardPacket(5, 0.1, math.inf))),
        ("not finite", "bwd", wire.encode("bwd", session, 0, now, bwd._replace(f_s_N=-math.inf))),
        ("not finite", "bwd", wire.encode("bwd", session, 0, now, bwd._replace(E_s_J=math.nan))),
        ("out of range", "fwd", wire.encode("fwd", session, 0, now, ForwardPacket(5, 1e308, 0.0))),
        ("out of range", "fwd", wire.encode("fwd", session, 0, now, ForwardPacket(1 << 60, 0.1, 0.0))),
        ("out of range", "bwd", wire.encode("bwd", session, 0, now, bwd._replace(f_s_N=1e308))),
        ("out of range", "bwd", wire.encode("bwd", session, 0, now, bwd._replace(prev_applied_n=9))),
        ("type", "fwd", frame(["fwd", 3, session, 0, 0, now, True, 0.1, 0.0, 0.0, 0.0])),
        ("type", "bwd", frame(["bwd", 5, session, 0, 0, now, "5", 0.1, 0.0, 4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])),
        ("field count", "fwd", frame(["fwd", 3, session, 0, 0, now, 1, 0.1])),
    ]
    return out


def test_hostile_frames_at_ten_times_the_tick_rate_are_counted_by_reason_and_change_nothing(demo, tmp_path):
    import zenoh

    session = "hostile-" + os.urandom(3).hex()
    save = tmp_path / "run.rrd"
    d = demo("--duration", "10", "--json", "--session", session, "--save", str(save))
    t0 = int(d.wait_line(r"^running: t0 = (\d+) ns").group(1))
    endpoints = list(d.child_endpoints().values())
    rng = np.random.default_rng(7)
    captured: list[tuple[str, bytes]] = []
    with foreign_peer(endpoints) as z:
        # what the relay delivers, captured for replays (repeated and out-of-order sequence numbers)
        subs = [z.declare_subscriber(f"tdpc/{session}/{k}", lambda s, k=k: captured.append((k, s.payload.to_bytes())))
                for k in ("fwd/rx", "bwd/rx")]
        keys = ("fwd/rx", "bwd/rx", "fwd/tx", "bwd/tx")
        pubs = {k: z.declare_publisher(f"tdpc/{session}/{k}", congestion_control=zenoh.CongestionControl.BLOCK)
                for k in keys}
        matched(pubs.values())
        threading.Event().wait(max(t0 + 2_000_000_000 - time.time_ns(), 0) / 1e9)
        frames = hostile_frames(session, rng)
        # what each receiver must count, by reason: it sees the frames of its kind, and those of none
        expected = {r: {} for r in ("master", "slave", "relay")}
        # 10× the tick rate (ΔT = 10 ms: 1000 frames/s per key) for 3 s
        period_ns, end = 1_000_000, time.monotonic_ns() + 3_000_000_000
        i, next_ns = 0, time.monotonic_ns()
        while time.monotonic_ns() < end:
            reason, kind, f = frames[i % len(frames)]
            for k, p in pubs.items():
                if kind is None or k.startswith(kind):
                    p.put(f)
                    who = "relay" if k.endswith("tx") else ("slave" if k == "fwd/rx" else "master")
                    expected[who][reason] = expected[who].get(reason, 0) + 1
            i += 1
            next_ns += period_ns
            while time.monotonic_ns() < next_ns:
                pass
        # replays: frames the run delivered, again and in reverse order, on the receivers' keys
        replayed = {"fwd/rx": 0, "bwd/rx": 0}
        def valid(f: bytes) -> bool:        # the capture also holds this peer's own hostile frames
            try:
                return wire.decode(f, session=session).src != 1
            except wire.InvalidMessage:
                return False
        for k, f in reversed([(k, f) for k, f in captured if valid(f)][-400:]):
            pubs[k].put(f)
            replayed[k] += 1
        # another sender on the slave's key with a valid, fresh command: a second source
        impostor = [wire.encode("fwd", session, s, time.time_ns(), ForwardPacket(int((time.time_ns() - t0) // 10**7),
                                                                               0.9, 0.0), src=123) for s in range(50)]
        for f in impostor:
            pubs["fwd/rx"].put(f)
        for s in subs:
            s.undeclare()
    rc, out = d.finish(timeout=60)
    summary = json.loads(out)
    assert summary["stable"] and summary["min_W_true_J"] >= Bounds().passive_bound_J(summary["E_in_m_J"])
    rec = verified(save)
    for role in ("master", "slave"):                      # no non-finite value in any control state
        cols = rec.columns(role)
        assert all(np.all(np.isfinite(v)) for v in cols.values()), role
    reports = {r: rec.json(f"/{r}/report") for r in ("master", "slave", "relay")}
    per_reason = {r: reports[r]["rx"]["invalid_reasons"] for r in ("master", "slave")}
    per_reason["relay"] = {}
    for reasons in reports["relay"]["invalid_reasons"].values():
        for k, v in reasons.items():
            per_reason["relay"][k] = per_reason["relay"].get(k, 0) + v
    assert i >= 2500                                       # the flood really ran at ~1 kHz
    for role in ("master", "slave", "relay"):
        got = dict(per_reason[role])
        got.pop("second source", None)
        assert got == expected[role], role
    assert per_reason["slave"].get("second source", 0) == len(impostor)
    # replays are duplicates: dropped before the cores, counted
    assert reports["slave"]["rx"]["duplicates"] >= replayed["fwd/rx"]
    assert reports["master"]["rx"]["duplicates"] >= replayed["bwd/rx"]
    assert max(abs(rec.columns("slave")["v_m_mps"])) < 0.5   # the impostor's 0.9 m/s never applied


def test_a_second_demo_and_a_foreign_publisher_change_nothing(demo, tmp_path):
    """Two runs at once; a foreign peer connected to A's processes publishes on A's keys and on B's.

    Positive control: every frame it puts on A's keys (B's session inside) reaches
    A's receivers — its publishers matched them first — and is rejected as another
    session's, counted.  Isolation: nothing it puts on B's keys reaches anyone (A's
    counts are exactly the control's), and B, running beside A, counts no invalid
    frame.  Both runs are unchanged: stable, passive, every message accounted for.
    """
    import zenoh
    a_session, b_session = "iso-a-" + os.urandom(3).hex(), "iso-b-" + os.urandom(3).hex()
    a = demo("--duration", "8", "--json", "--session", a_session, "--save", str(tmp_path / "a.rrd"))
    b = demo("--duration", "8", "--json", "--session", b_session, "--save", str(tmp_path / "b.rrd"))
    a.wait_line(r"^running:")
    b.wait_line(r"^running:")
    keys, n = ("fwd/rx", "bwd/rx", "fwd/tx", "bwd/tx"), 100

    def frame(k: str, s: int) -> bytes:
        kind = k.split("/")[0]
        body = ForwardPacket(s, 0.5, 0.0) if kind == "fwd" else BackwardPacket(s, 0.5, 0.0, s - 1, 0.0, 0.0, 0.0)
        return wire.encode(kind, b_session, s, time.time_ns(), body, src=9)
    block = zenoh.CongestionControl.BLOCK
    with foreign_peer(list(a.child_endpoints().values())) as z:
        on_a = {k: z.declare_publisher(f"tdpc/{a_session}/{k}", congestion_control=block) for k in keys}
        on_b = {k: z.declare_publisher(f"tdpc/{b_session}/{k}", congestion_control=block) for k in keys}
        matched(on_a.values())                       # A's subscribers are there: what is put reaches them
        for s in range(n):
            for k in keys:
                on_a[k].put(frame(k, s))
                on_b[k].put(frame(k, s))
    reasons = {}
    for name, d in (("a", a), ("b", b)):
        rc, out = d.finish(timeout=60)
        m = json.loads(out)
        assert rc == 0 and m["stable"] and m["passive"], m.get("events")
        assert all(x["accounted"] for x in m["network_directions"].values()), m["network_directions"]
        rec = verified(tmp_path / f"{name}.rrd")
        reports = {r: rec.json(f"/{r}/report") for r in ("master", "slave", "relay")}
        reasons[name] = {"slave": reports["slave"]["rx"]["invalid_reasons"],
                         "master": reports["master"]["rx"]["invalid_reasons"],
                         **{f"relay {d}": r for d, r in reports["relay"]["invalid_reasons"].items()}}
    assert reasons["a"] == {r: {"session": n} for r in ("slave", "master", "relay fwd", "relay bwd")}
    assert all(r == {} for r in reasons["b"].values()), reasons["b"]


def test_every_process_listens_on_loopback_only(demo):
    d = demo("--duration", "6")
    d.wait_line(r"^running:")
    pids = set(d.child_pids().values()) | {d.proc.pid}
    ss = subprocess.run(["ss", "-Htlnp"], capture_output=True, text=True, timeout=10).stdout
    ours = [line for line in ss.splitlines() if any(f"pid={p}," in line for p in pids)]
    assert len(ours) >= 3, ss
    for line in ours:
        local = line.split()[3]
        assert re.match(r"127\.0\.0\.1:\d+$", local), line
    d.finish(timeout=60)
