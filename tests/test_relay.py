"""The relay's scheduler on a scripted clock: due times, applied delays, drops, rejects, the log."""

from clocks import ScriptedClock
from tdpc_net import profiles, wire
from tdpc_net.messages import BackwardPacket, ForwardPacket
from tdpc_net.runtime.relay import Relay

MS = 1_000_000
T0 = 10**15            # the grid start, realtime [ns]


class Pub:
    def __init__(self, clock: ScriptedClock):
        self.clock, self.sent = clock, []

    def put(self, frame: bytes) -> None:
        self.sent.append((self.clock.now_ns(), frame))


def relay(profile: profiles.Profile) -> tuple[Relay, ScriptedClock, list[Pub]]:
    clock = ScriptedClock(t_ns=T0)
    pubs = [Pub(clock), Pub(clock)]
    return Relay(profile, "s", T0, pubs, offset_ns=0, clock=clock), clock, pubs


def fwd(seq: int, stamp_ns: int) -> bytes:
    return wire.encode("fwd", "s", seq, stamp_ns, ForwardPacket(seq, 0.1, 0.0))


def bwd(seq: int, stamp_ns: int) -> bytes:
    return wire.encode("bwd", "s", seq, stamp_ns, BackwardPacket(seq, 0.5, 0.0, seq - 1, 0.1, 0.0, 0.0))


def test_each_message_is_published_when_its_delay_is_over_and_not_before():
    r, clock, (f, b) = relay(profiles.constant(0.2, 0.3))
    r.schedule(0, fwd(0, T0))
    r.schedule(1, bwd(0, T0))
    clock.t_ns = T0 + 200 * MS - 1
    r.publish_due()
    assert f.sent == [] and b.sent == []
    clock.t_ns = T0 + 200 * MS
    r.publish_due()
    assert [t for t, _ in f.sent] == [T0 + 200 * MS] and b.sent == []
    clock.t_ns = T0 + 300 * MS + 5 * MS       # published late by 5 ms: the applied delay says so
    r.publish_due()
    assert len(b.sent) == 1
    out = r.finish(_empty(), drain_s=0.0)
    assert out["counts"]["fwd"]["delivered"] == out["counts"]["bwd"]["delivered"] == 1
    assert out["delay_error_us"]["fwd"]["max"] == 0.0
    assert abs(out["delay_error_us"]["bwd"]["max"] - 5000.0) <= 5000.0 * 0.012


def test_a_lossy_profile_counts_what_it_drops_and_delivers_the_rest_in_order():
    lossy = profiles.parse({"seed": 3, "forward": {"delay_ms": 50, "loss_pct": 30}, "backward": {}},
                           name="lossy", source="test", base_dir=None)
    r, clock, (f, _) = relay(lossy)
    for seq in range(200):
        r.schedule(0, fwd(seq, T0 + seq * 10 * MS))
    clock.t_ns = T0 + 10**10
    r.publish_due()
    c = r.counts["fwd"]
    assert c["received"] == 200 and c["dropped"] + c["delivered"] == 200 and 30 < c["dropped"] < 90
    seqs = [wire.decode(frame, session="s", kind="fwd").seq for _, frame in f.sent]
    assert seqs == sorted(seqs) and c["out_of_order"] == 0


def test_frames_of_another_session_or_an_earlier_run_are_rejected_by_reason():
    r, clock, _ = relay(profiles.constant(0.0, 0.0))
    r.schedule(0, wire.encode("fwd", "other", 0, T0, ForwardPacket(0, 0.1, 0.0)))
    r.schedule(0, fwd(1, T0 - 10**10))          # stamped long before this run's start
    r.schedule(0, b"\x00" * 12)
    assert r.counts["fwd"]["invalid"] == 3 and r.counts["fwd"]["received"] == 0
    assert r.invalid_reasons["fwd"]["stamped before this run"] == 1 and len(r.invalid_reasons["fwd"]) == 3


def _empty():
    import queue
    return queue.SimpleQueue()


def test_the_relay_looks_for_arrivals_as_often_as_the_least_time_they_had_to_spare_requires():
    from tdpc_net.runtime.relay import POLL_MAX_NS, POLL_MIN_NS, SLACK_WINDOW
    r, clock, _ = relay(profiles.constant(0.2, 0.3))
    assert r.poll_ns() == POLL_MIN_NS                     # nothing known yet: as often as it may
    r.schedule(0, fwd(0, T0))                             # 200 ms to spare: a look every 5 ms is plenty
    assert r.poll_ns() == POLL_MAX_NS
    clock.t_ns = T0 + 190 * MS                            # taken in late: 10 ms to spare, a look every 2.5 ms
    r.schedule(0, fwd(1, T0))
    assert r.poll_ns() == 10 * MS // 4
    clock.t_ns = T0
    for i in range(2 * SLACK_WINDOW):                     # two windows of 200 ms to spare forget the 10 ms
        r.schedule(0, fwd(2 + i, T0))
    assert r.poll_ns() == POLL_MAX_NS
    z, _, _ = relay(profiles.constant(0.0, 0.0))          # no delay: no time to spare
    z.schedule(0, fwd(0, T0))
    assert z.poll_ns() == POLL_MIN_NS


class CountingRecorder:
    """Stands in for the relay's spool writer: blocks queued, written one a pump; rows written counted."""

    def __init__(self):
        self.pending, self.rows, self.most_pending = [], 0, 0

    def names(self, path, names):
        pass

    def queue(self, path, values, **timelines):
        self.pending.append(len(values))
        self.most_pending = max(self.most_pending, len(self.pending))

    def pump(self) -> bool:
        if not self.pending:
            return False
        self.rows += self.pending.pop(0)
        return True


class MillisecondInbox:
    """One frame of a direction per millisecond of the scripted clock, as a 1 kHz sender puts them."""

    def __init__(self, clock: ScriptedClock, make):
        self.clock, self.make, self.next_ms = clock, make, 0

    def drain(self):
        out = []
        while T0 + self.next_ms * MS <= self.clock.t_ns:
            out.append(self.make(self.next_ms, T0 + self.next_ms * MS))
            self.next_ms += 1
        return out


def test_a_relay_with_no_time_to_spare_still_records_and_keeps_its_log_bounded():
    # zero delay at 1 kHz: every arrival is due at once and the relay looks again every
    # POLL_MIN_NS, never idle for a spool write; its log of delivered messages must still
    # be recorded as it goes, not held (and grown) until the end of the run
    import threading
    clock = ScriptedClock(t_ns=T0)
    pubs = [Pub(clock), Pub(clock)]
    rec = CountingRecorder()
    r = Relay(profiles.constant(0.0, 0.0), "s", T0, pubs, offset_ns=0, clock=clock, recorder=rec, block=100)
    longest = 0

    class Watch(MillisecondInbox):
        def drain(self):
            nonlocal longest
            longest = max(longest, len(r.log["fwd"]["seq"]), len(r.log["bwd"]["seq"]))
            return super().drain()

    r.run([Watch(clock, fwd), Watch(clock, bwd)], T0 + 5000 * MS, threading.Event())
    assert len(pubs[0].sent) >= 4990 and len(pubs[1].sent) >= 4990     # every message out, at once
    assert longest <= 4 * r.block                   # recorded as it went: at most a few blocks held
    assert rec.most_pending <= 12                   # and written as it went: two passes' blocks at most
    assert rec.rows >= 2 * 2 * (5000 - 4 * r.block)  # delay and message rows of both directions
