"""Shared process helpers that need no network: joining a running tick grid."""

import pytest

from tdpc_net.runtime.pacing import join_tick

DT = 10_000_000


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
