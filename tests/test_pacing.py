"""Pacing on a scripted clock: deadlines, skips, catch-up, a stop, joining a running grid."""

import threading

import pytest

from clocks import ScriptedClock
from tdpc_net.runtime.pacing import Pacer, join_tick

DT = 10_000_000


def pacer(n_ticks: int = 10, **kw) -> tuple[Pacer, ScriptedClock]:
    clock = ScriptedClock(t_ns=0)
    return Pacer(DT, DT, n_ticks, clock=clock, **kw), clock


def test_every_tick_on_its_deadline_with_the_lateness_recorded():
    p, clock = pacer(5)
    clock.late_ns = [0, 300_000, 0, 50_000, 0]
    ticks = []
    while (t := p.next()) is not None:
        ticks.append(t)
        clock.work(1_000_000)
    assert ticks == [(n, []) for n in range(5)]
    s = p.summary()
    assert (s["ticks"], s["missed_deadlines"]) == (5, 0)
    assert s["period_error_us"]["max"] == pytest.approx(300.0, rel=0.012)
    assert s["step_us"]["p50"] == pytest.approx(1000.0, rel=0.012)


def test_a_stall_longer_than_half_a_period_skips_the_missed_ticks_and_never_runs_late():
    p, clock = pacer(10)
    assert p.next() == (0, [])
    clock.work(int(3.6 * DT))                 # tick 0's work overran: deadlines 1, 2, 3 passed
    n, skipped = p.next()
    assert (n, skipped) == (4, [1, 2, 3]) and p.missed == 3
    assert clock.now_ns() == DT + 4 * DT      # it waited for tick 4's deadline, not ran at once


def test_within_half_a_period_a_late_tick_still_runs():
    p, clock = pacer(10)
    p.next()
    clock.work(DT + DT // 2)                  # exactly half a period past tick 1's deadline
    assert p.next() == (1, [])
    assert p.period_error_ns[-1] == DT // 2 and p.missed == 0


def test_ticks_skipped_at_the_end_are_kept_for_the_caller():
    p, clock = pacer(5)
    for _ in range(3):
        p.next()
    clock.work(5 * DT)
    assert p.next() is None and p.trailing_skipped == [3, 4] and p.missed == 2


def test_a_stop_ends_the_pacing_at_the_next_tick():
    stop = threading.Event()
    p, clock = pacer(100, stop=stop)
    p.next()
    stop.set()
    assert p.next() is None and p.summary()["ticks"] == 1


def test_a_process_joining_late_starts_at_its_first_tick():
    p, clock = pacer(10, first_tick=6)
    assert p.next() == (6, []) and clock.now_ns() == DT + 6 * DT


@pytest.mark.parametrize("now, first", [
    (-10**9, 0),                      # before the grid starts: from tick 0
    (-DT, 1),                         # tick 0 only 10 ms ahead: too close, tick 1
    (0, 2),                           # at t0: the next tick at least 20 ms ahead
    (5 * DT + 1, 8),
    (10**9, 102),
])
def test_a_process_joins_at_the_first_tick_it_can_still_make(now, first):
    t0 = 10**12
    assert join_tick(t0, DT, t0 + now) == first
    assert first == 0 or t0 + first * DT >= t0 + now + 20_000_000


def test_the_clock_learns_how_late_its_sleeps_end_and_spins_no_more_than_that():
    import threading
    import time
    from tdpc_net.runtime.pacing import MonotonicClock
    clock, stop = MonotonicClock(), threading.Event()
    asked = 1_000_000
    seen: list[int] = []
    for _ in range(10 * MonotonicClock.LEARN_FIRST):     # real sleeps, each 100 µs before its spin
        if clock.learned_spin_ns is not None:
            break
        seen = sorted(clock._overshoot_ns)                # what the next sleep may learn from
        deadline = time.monotonic_ns() + asked + 100_000
        assert clock.wait_until(deadline, stop, asked) is False and time.monotonic_ns() >= deadline
    # learnt before the sleep after the first LEARN_FIRST: their 99th percentile, plus the margin
    assert len(seen) == MonotonicClock.LEARN_FIRST
    assert clock.learned_spin_ns == max(seen[(99 * len(seen)) // 100], 0) + MonotonicClock.SPIN_MARGIN_NS
    # then again after LEARN_SLEEPS more, from them alone
    clock._overshoot_ns[:] = type(clock._overshoot_ns)("q", range(1000, 1000 + MonotonicClock.LEARN_SLEEPS))
    clock.wait_until(time.monotonic_ns() + 200_000, stop, 100_000)
    assert clock.learned_spin_ns == 1000 + (99 * MonotonicClock.LEARN_SLEEPS) // 100 + MonotonicClock.SPIN_MARGIN_NS
    # a caller that allows a 20 ms spin spins what was learnt (7 µs), not 20 ms: the CPU says so
    cpu = time.thread_time_ns()
    clock.wait_until(time.monotonic_ns() + 30_000_000, stop, 20_000_000)
    assert time.thread_time_ns() - cpu < 10_000_000
