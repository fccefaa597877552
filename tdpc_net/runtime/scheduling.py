"""The launcher's threads yield to the paced children while a run goes on (Linux scheduling)."""

from __future__ import annotations

import os


def yield_to_children(idle: bool) -> bool:
    """While the run goes on, every thread of the launcher yields to the children's loops.

    SCHED_IDLE runs a thread only when a CPU has nothing else to do, and a
    waking child preempts it at once; switching to it and back needs no
    privilege.  Linux schedules threads, so all of the launcher's (its own, the
    Zenoh runtime's, the Rerun SDK's) are switched.  Not during start-up and
    shut-down, when the children's imports would starve the launcher, and not
    at all where the switch back is not allowed (an unprivileged user whose
    RLIMIT_NICE is below 20).  Returns whether the switch was made.
    """
    if idle and not _may_leave_sched_idle():
        return False
    policy = os.SCHED_IDLE if idle else os.SCHED_OTHER
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(tid), policy, os.sched_param(0))
        except OSError:                 # a thread that has just ended
            pass
    return True


def _may_leave_sched_idle() -> bool:
    """Leaving SCHED_IDLE needs RLIMIT_NICE ≥ 20 (nice 0 allowed) or privilege (Linux)."""
    import resource
    if not hasattr(os, "SCHED_IDLE") or not os.path.isdir("/proc/self/task"):
        return False
    soft = resource.getrlimit(resource.RLIMIT_NICE)[0]
    return os.geteuid() == 0 or soft == resource.RLIM_INFINITY or soft >= 20
