"""The receive accounting of master and slave: reasons, duplicates, a restarted sender."""

from tdpc_net.controllers import registry
from tdpc_net.runtime.endpoint import RxCounter
from tdpc_net import wire
from tdpc_net.messages import ForwardPacket


def fwd(seq: int, src: int, n: int = 1, stamp_ns: int = 10) -> bytes:
    return wire.encode("fwd", "s", seq, stamp_ns, ForwardPacket(n, 0.1, 0.0), src=src)


def test_a_new_sender_identity_is_a_restart_only_after_the_sender_was_seen_gone():
    losses = [0]
    rx = RxCounter(losses=lambda: losses[0])
    assert rx.accept(fwd(0, src=7), "s", "fwd") is not None
    assert rx.accept(fwd(0, src=7), "s", "fwd") is None and rx.duplicates == 1
    assert rx.accept(fwd(1, src=8), "s", "fwd") is None            # the sender is alive: an impostor
    assert rx.reasons == {"second source": 1} and rx.restarts == 0
    losses[0] = 1                                                  # liveliness: the sender went away
    env = rx.accept(fwd(0, src=8), "s", "fwd")                     # its restart: seq 0 again, not a duplicate
    assert env is not None and rx.restarts == 1
    assert rx.accept(fwd(5, src=7), "s", "fwd") is None            # the old process's late frame
    assert rx.reasons == {"second source": 1, "old source": 1}
    assert rx.accept(fwd(1, src=9), "s", "fwd") is None            # no loss since the restart: rejected
    assert rx.summary()["sender_restarts"] == 1 and rx.received == 2


def test_rejections_are_counted_by_their_stable_reason():
    rx = RxCounter(not_before_ns=100)
    for frame in (b"", b"\x00" * 9, wire.encode("fwd", "other", 0, 200, ForwardPacket(1, 0.1, 0.0)),
                  wire.encode("fwd", "s", 0, 200, ForwardPacket(1, float("nan"), 0.0)), fwd(0, src=1)):
        assert rx.accept(frame, "s", "fwd") is None
    assert rx.reasons == {"too short": 1, "crc": 1, "session": 1, "not finite": 1, "stamped before this run": 1}
    assert rx.invalid == 5


def test_the_same_sender_is_back_only_with_a_frame_stamped_after_it_was_seen_gone():
    losses = [0]
    rx = RxCounter(losses=lambda: losses[0])
    rx.accept(fwd(0, src=7, stamp_ns=100), "s", "fwd")
    losses[0] = 1
    rx.mark_lost(500)
    rx.accept(fwd(1, src=7, stamp_ns=400), "s", "fwd")            # in flight when it went: not a sign of life
    assert not rx.resumed
    rx.accept(fwd(2, src=7, stamp_ns=600), "s", "fwd")            # sent after: the same process is back
    assert rx.resumed and rx.restarts == 0
    rx.resumed = False
    rx.mark_lost(700)
    rx.accept(fwd(0, src=8, stamp_ns=800), "s", "fwd")            # a new process instead: a restart
    assert rx.restarts == 1 and not rx.resumed


def test_deadlines_missed_in_the_safe_state_are_safe_ticks():
    """The loop with the real core: a peer lost at tick 2, ticks 4 and 5 missed, back at 7."""
    from types import SimpleNamespace

    from tdpc_net.runtime.endpoint import _master_loop
    from tdpc_net.master import MasterCore
    from tdpc_net.scenario import Scenario

    ticks = iter([(0, []), (1, []), (2, []), (3, []), (6, [4, 5]), (7, [])])
    pacer = SimpleNamespace(next=lambda: next(ticks, None), trailing_skipped=[])
    down = {2, 3, 6}                                        # ticks at which the peer is gone
    faults = SimpleNamespace(long_gap=lambda skipped: False, lost=[],
                             check=lambda n: n in down)
    rx = SimpleNamespace(resumed=False, mark_lost=lambda wall_ns: None)
    link = SimpleNamespace(received=lambda: ([], None), rx=rx, send=lambda pkt: None, stamp_now_ns=lambda: 0)
    records = []
    sc = Scenario()
    _master_loop(MasterCore(sc, control=registry.master(sc)), pacer, link, records.append, lambda: None, faults)
    assert [r.n for r in records] == list(range(8))
    assert [r.safe for r in records] == [False, False, True, True, True, True, True, False]
    assert [r.skipped for r in records] == [False] * 8      # booked as safe, not as held commands


class ScriptedWatch:
    """Liveliness as a script: ``changes[tick]`` are the (role, alive) seen at that tick."""

    def __init__(self, roles, changes):
        self.roles, self.changes, self.alive, self.tick = roles, changes, set(roles), 0

    def poll(self):
        out = self.changes.get(self.tick, [])
        for role, up in out:
            (self.alive.add if up else self.alive.discard)(role)
        return out

    @property
    def all_up(self):
        return self.alive == set(self.roles)


def faults(changes, dt_ns=10_000_000):
    from tdpc_net.runtime.endpoint import FaultWatch
    watch = ScriptedWatch(("relay", "slave"), changes)
    report = {}
    return FaultWatch(watch, report, dt_ns, wall_ns=lambda: 42), watch, report


def run_ticks(f, watch, n):
    safe, lost = [], {}
    for tick in range(n):
        watch.tick = tick
        safe.append(f.check(tick))
        if f.lost:
            lost[tick] = list(f.lost)
    run_ticks.lost = lost
    return safe


def test_a_lost_peer_makes_the_loop_safe_until_every_peer_has_been_back_for_the_resume_time():
    f, watch, report = faults({10: [("slave", False)], 30: [("slave", True)]})
    safe = run_ticks(f, watch, 80)
    resume = f.resume_ticks                            # 0.2 s at 10 ms: 20 ticks
    assert resume == 20
    assert safe == [False] * 10 + [True] * (20 + resume) + [False] * (80 - 30 - resume)
    assert run_ticks.lost == {10: ["slave"]}                # seen gone on that tick only
    assert report["peer_events"] == [{"tick": 10, "peer": "slave", "alive": False, "wall_ns": 42},
                                     {"tick": 30, "peer": "slave", "alive": True, "wall_ns": 42}]


def test_a_flapping_peer_is_followed_from_its_last_return():
    f, watch, _ = faults({5: [("relay", False)], 8: [("relay", True)], 9: [("relay", False)],
                          15: [("relay", True)]})
    safe = run_ticks(f, watch, 60)
    assert safe.index(False, 5) == 15 + f.resume_ticks and all(safe[5:35])
    assert run_ticks.lost == {5: ["relay"], 9: ["relay"]}


def test_missed_ticks_longer_than_a_lease_are_a_gap_in_the_safe_state():
    from tdpc_net.runtime.transport import LEASE_MS
    f, _, _ = faults({})
    lease_ticks = LEASE_MS * 1_000_000 // f.dt_ns
    assert not f.long_gap(list(range(lease_ticks))) and f.long_gap(list(range(lease_ticks + 1)))
