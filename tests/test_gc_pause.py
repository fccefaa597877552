"""The tick loops' collector pause: off inside, restored after, whatever the block does."""

import gc

import pytest

from tdpc_net.gc_pause import paused_gc


def test_the_collector_is_off_inside_and_as_before_after():
    assert gc.isenabled()
    with paused_gc():
        assert not gc.isenabled()
    assert gc.isenabled()
    gc.disable()
    try:
        with paused_gc():
            assert not gc.isenabled()
        assert not gc.isenabled()            # it was off before: it stays off
    finally:
        gc.enable()


def test_a_failing_block_still_restores_the_collector():
    with pytest.raises(RuntimeError, match="tick failed"):
        with paused_gc(collect_first=True):
            raise RuntimeError("tick failed")
    assert gc.isenabled()


def test_collect_first_frees_the_set_ups_cycles_before_the_loop():
    import weakref

    class Node:
        pass
    gc.disable()                             # no automatic collection while the cycle is made
    try:
        a, b = Node(), Node()
        a.other, b.other = b, a              # a cycle: only the collector frees it
        alive = weakref.ref(a)
        del a, b
        assert alive() is not None
        with paused_gc():
            assert alive() is not None       # the offline simulator's pause collects nothing
        with paused_gc(collect_first=True):
            assert alive() is None           # a real-time process's does, before its first tick
    finally:
        gc.enable()
