"""Linux scheduling: the launcher's threads yield to the paced children while a run goes on, a paced
process's other threads never break into its ticks, the relay's releases preempt the endpoints'
ticks, and ``--rt`` puts the paced threads under real-time scheduling (docs/runtime.md, "Pacing on the
test machine")."""

from __future__ import annotations

import logging
import os
import threading

log = logging.getLogger("tdpc_net.scheduling")


def yield_to_children(idle: bool, *, live: bool = False) -> bool:
    """While the run goes on, every thread of the launcher yields to the children's loops.

    SCHED_IDLE runs a thread only when a CPU has nothing else to do, and a
    waking child preempts it at once; switching to it and back needs no
    privilege.  Linux schedules threads, so all of the launcher's (its own, the
    Zenoh runtime's, the Rerun SDK's) are switched.  Not during start-up and
    shut-down, when the children's imports would starve the launcher, and not
    at all where the switch back is not allowed (an unprivileged user whose
    RLIMIT_NICE is below 20).  With a ``live`` viewer SCHED_BATCH instead: the
    viewer draws what the launcher sends, and under SCHED_IDLE any busy process
    — the browser's own software rasteriser here — starved the launcher, and the
    web viewer fell 14 s behind a 30 s run; SCHED_BATCH keeps a fair share without
    breaking into a child's tick.  Returns whether the switch was made.
    """
    if idle and not live and not _may_leave_sched_idle():
        return False
    _threads_to((os.SCHED_BATCH if live else os.SCHED_IDLE) if idle else os.SCHED_OTHER)
    return True


def _threads_to(policy: int, *, but: int | None = None) -> int:
    """Every thread of this process (but the one of native id ``but``) under ``policy``; how many."""
    moved = 0
    for tid in (int(t) for t in os.listdir("/proc/self/task")):
        if tid == but:
            continue
        try:
            os.sched_setscheduler(tid, policy, os.sched_param(0))
            moved += 1
        except OSError:                 # a thread that has just ended
            pass
    return moved


def _may_leave_sched_idle() -> bool:
    """Leaving SCHED_IDLE needs RLIMIT_NICE ≥ 20 (nice 0 allowed) or privilege (Linux)."""
    import resource
    if not hasattr(os, "SCHED_IDLE") or not os.path.isdir("/proc/self/task"):
        return False
    soft = resource.getrlimit(resource.RLIMIT_NICE)[0]
    return os.geteuid() == 0 or soft == resource.RLIM_INFINITY or soft >= 20


def background_threads() -> int:
    """Every thread of the process but the calling (pacing) one to SCHED_BATCH; how many were moved.

    A thread woken under Linux's normal policy may preempt the running one: each put
    woke Zenoh's send thread, each arrival its receive thread, and they broke into the
    tick they were woken from — ~2 involuntary switches per tick.  SCHED_BATCH is the
    normal policy without wake-up preemption: those threads run when the tick is done
    or on another core.  No privilege is needed.  Call it once Zenoh's threads exist
    (threads they start later inherit it).  At 1 kHz here: tick work p50 master
    275 → 190 µs, slave 170 → 115 µs, 3–5 % of a core less per process, and the relay's
    forward releases 25–35 → 4 µs late (p50) (docs/runtime.md, "Where a tick's time goes").
    """
    if not hasattr(os, "SCHED_BATCH") or not os.path.isdir("/proc/self/task"):     # not Linux
        return 0
    return _threads_to(os.SCHED_BATCH, but=threading.get_native_id())


#: the time slice the relay's pacing thread asks for [ns]: the least Linux allows
RELAY_SLICE_NS = 100_000


def short_slice(slice_ns: int = RELAY_SLICE_NS) -> bool:
    """Ask Linux for a short time slice for the calling thread (no privilege needed, no ``--rt``).

    Linux's fair scheduler (EEVDF, 6.6 on; a thread's own slice since 6.12) gives a
    thread that asks for a shorter slice an earlier deadline: when it wakes it preempts
    a thread that asked for the default (1.4 ms here) instead of waiting for it.  The
    relay's releases fall due while master and slave run their ticks on the same
    cores; with its slice at 100 µs they fall due on time far more often
    (docs/runtime.md, "Where a tick's time goes", has the figures).  Per
    thread: the relay's pacing thread calls it.  Returns whether Linux took the request
    (an older kernel takes it and ignores it).
    """
    import ctypes
    import struct
    # struct sched_attr: size, policy (SCHED_OTHER), flags, nice, priority, runtime (the slice), …
    attr = struct.pack("IIQiIQQQII", 56, 0, 0, 0, 0, slice_ns, 0, 0, 0, 0)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.syscall(_SYS_SCHED_SETATTR.get(os.uname().machine, -1), 0,
                            ctypes.create_string_buffer(attr, len(attr)), 0) == 0
    except (OSError, AttributeError):
        return False


#: sched_setattr's system call number (Linux)
_SYS_SCHED_SETATTR = {"x86_64": 314, "aarch64": 274, "armv7l": 380, "riscv64": 274}


#: SCHED_FIFO priority of each role's pacing thread under ``--rt``: the relay's releases
#: preempt the endpoints' ticks (all three wake on the same grid phase)
RT_PRIORITY = {"relay": 60, "master": 50, "slave": 50}

#: the core each paced process is pinned to under ``--rt``, when there are enough for the
#: three and one more for everything else (Zenoh's threads, the launcher, the system)
RT_CORE_INDEX = {"master": 1, "slave": 2, "relay": 3}


def realtime_pacing(role: str) -> dict[str, object]:
    """``--rt``: real-time scheduling for the calling thread — the pacing one — only.

    Call it once Zenoh's threads exist (a thread inherits its creator's policy, and a
    whole process under SCHED_FIFO livelocks: Zenoh's own threads would spin at
    real-time priority against the loop).  SCHED_FIFO at :data:`RT_PRIORITY`, the
    process's memory locked (``mlockall``: no page fault in a tick), and the thread
    pinned to a core of its own where the machine has one per paced process and one
    more.  What the OS refuses is left as it was and said.  Returns what was done.
    """
    import ctypes
    done: dict[str, object] = {"policy": "other", "priority": 0, "memory_locked": False, "core": None}
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY[role]))
        done.update(policy="fifo", priority=RT_PRIORITY[role])
    except (OSError, AttributeError) as exc:
        done["refused"] = f"SCHED_FIFO: {exc}"
        log.warning(f"--rt: real-time scheduling is not permitted here ({exc}); the {role} runs "
                    "under normal scheduling")
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        done["memory_locked"] = libc.mlockall(3) == 0       # MCL_CURRENT | MCL_FUTURE
    except (OSError, AttributeError):
        pass
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) > max(RT_CORE_INDEX.values()):
        core = cores[RT_CORE_INDEX[role]]
        os.sched_setaffinity(0, {core})
        done["core"] = core
    else:
        done["core_note"] = f"{len(cores)} cores: too few to give each paced process its own"
    return done
