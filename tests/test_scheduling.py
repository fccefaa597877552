"""Linux scheduling of the runtime's threads: the pacing thread's timer slack, the relay's short slice and ``--rt``."""

from __future__ import annotations

import ctypes
import os
import threading

import pytest

from tdpc_net.runtime import pacing, scheduling


def timer_slack_ns() -> int:
    """the calling thread's timer slack (prctl PR_GET_TIMERSLACK)"""
    return ctypes.CDLL(None).prctl(30, 0, 0, 0, 0)


def in_a_thread(fn):
    """``fn()`` run in a thread of its own (what it changes is that thread's), with the thread's id"""
    out = {}

    def run():
        out["result"], out["tid"] = fn(), threading.get_native_id()
        out["slack"] = timer_slack_ns()
        out["policy"] = os.sched_getscheduler(0)
    t = threading.Thread(target=run)
    t.start()
    t.join(10)
    return out


def test_the_pacing_thread_s_timer_slack_is_1_ns_and_no_other_thread_s():
    before = timer_slack_ns()
    got = in_a_thread(pacing.tight_timer_slack)
    assert got["result"] is True and got["slack"] == 1
    assert timer_slack_ns() == before > 1


def test_rt_puts_the_calling_thread_alone_under_sched_fifo_and_locks_memory():
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError as exc:
        pytest.skip(f"real-time scheduling is not permitted here: {exc}")
    try:
        got = in_a_thread(lambda: scheduling.realtime_pacing("relay"))
    finally:
        ctypes.CDLL(None).munlockall()
    done = got["result"]
    assert done["policy"] == "fifo" and done["priority"] == scheduling.RT_PRIORITY["relay"]
    assert got["policy"] == os.SCHED_FIFO and os.sched_getscheduler(0) == os.SCHED_OTHER
    assert done["memory_locked"] is True
    if len(os.sched_getaffinity(0)) <= max(scheduling.RT_CORE_INDEX.values()):
        assert done["core"] is None and "too few" in done["core_note"]


def thread_slice_ns() -> int | None:
    """the calling thread's time slice as Linux reports it (/proc/thread-self/sched), None where it does not"""
    try:
        with open("/proc/thread-self/sched") as f:
            return next((int(line.split(":")[1]) for line in f if line.startswith("se.slice")), None)
    except OSError:
        return None


def test_the_relay_s_pacing_thread_asks_for_a_short_slice_under_normal_scheduling_and_no_other_thread_does():
    before = thread_slice_ns()
    got = in_a_thread(lambda: (scheduling.short_slice(), thread_slice_ns()))
    took, slice_ns = got["result"]
    assert took is True and got["policy"] == os.SCHED_OTHER      # no real-time policy for it
    if before is None:
        pytest.skip("this kernel does not report a thread's slice (/proc/thread-self/sched)")
    assert slice_ns == scheduling.RELAY_SLICE_NS and thread_slice_ns() == before != slice_ns


def test_every_other_thread_of_the_process_goes_to_sched_batch_and_the_calling_one_stays():
    # in a process of its own: the test process's threads are left as they are
    import json
    import subprocess
    import sys
    script = """
import json, os, threading
from tdpc_net.runtime import scheduling
hold = threading.Event()
helpers = [threading.Thread(target=hold.wait) for _ in range(2)]
for t in helpers:
    t.start()
moved = scheduling.background_threads()
print(json.dumps({"moved": moved, "helpers": [os.sched_getscheduler(t.native_id) for t in helpers],
                  "caller": os.sched_getscheduler(0)}))
hold.set()
"""
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout)
    assert got["moved"] >= 2 and got["helpers"] == [os.SCHED_BATCH, os.SCHED_BATCH]
    assert got["caller"] == os.SCHED_OTHER


def test_the_launcher_yields_to_the_children_idle_or_with_a_live_viewer_batch_and_comes_back():
    import json
    import subprocess
    import sys
    script = """
import json, os, threading
from tdpc_net.runtime import scheduling
hold = threading.Event()
helper = threading.Thread(target=hold.wait)
helper.start()
policies = lambda: [os.sched_getscheduler(0), os.sched_getscheduler(helper.native_id)]
out = {}
for live in (False, True):
    out[str(live)] = [scheduling.yield_to_children(True, live=live), policies()]
    scheduling.yield_to_children(False)
    out[str(live)].append(policies())
hold.set()
print(json.dumps(out))
"""
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout)
    assert got["True"] == [True, [os.SCHED_BATCH] * 2, [os.SCHED_OTHER] * 2]     # needs no privilege
    if not got["False"][0]:
        pytest.skip("leaving SCHED_IDLE is not permitted here (RLIMIT_NICE < 20): the launcher stays as it is")
    assert got["False"] == [True, [os.SCHED_IDLE] * 2, [os.SCHED_OTHER] * 2]
