"""Clocks and pacing: the realtime grid start mapped to the monotonic clock, absolute deadlines.

The launcher fixes the grid start ``t0`` on the realtime clock (so that hosts
synchronised by NTP/PTP share it); each process maps it once to its monotonic
clock (:func:`realtime_offset_ns`) and paces on absolute deadlines
``t0 + n·ΔT`` (:class:`Pacer`).
"""

from __future__ import annotations

import threading
import time
from array import array
from typing import Any

import numpy as np

from tdpc_net.histogram import LogHistogram


def realtime_offset_ns() -> int:
    """realtime − monotonic, sampled tightly (the smallest of a few bracketed reads)."""
    best, offset = None, 0
    for _ in range(5):
        a = time.monotonic_ns()
        r = time.time_ns()
        b = time.monotonic_ns()
        if best is None or b - a < best:
            best, offset = b - a, r - (a + b) // 2
    return offset


#: how long a paced loop may spin before a deadline: at least what a 1 ms sleep may overshoot
#: here with the thread's timer slack at 1 ns (p99 45–67 µs), a twentieth of a longer period
#: (10 ms sleeps overshoot ~130 µs), at most SPIN_MAX_NS (docs/runtime.md)
SPIN_NS, SPIN_MAX_NS = 50_000, 300_000


def spin_for(dt_ns: int) -> int:
    """The most a loop of period ``dt_ns`` spins (its clock may learn to spin less)."""
    return min(SPIN_MAX_NS, max(SPIN_NS, dt_ns // 20))


#: the longest single sleep: a stop (SIGTERM sets it) is seen at least this often
SLEEP_SLICE_NS = 50_000_000


def tight_timer_slack() -> bool:
    """Set the calling thread's timer slack to 1 ns (Linux ``prctl``): its sleeps end when asked.

    Linux lets a normal thread's timer expire up to 50 µs late by default, so that
    wake-ups can be batched; a paced loop would spin that away.  Per thread: the
    pacing thread calls it.  Returns whether it was set.
    """
    import ctypes
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(29, ctypes.c_ulong(1), 0, 0, 0) == 0     # PR_SET_TIMERSLACK
    except (OSError, AttributeError):
        return False


class MonotonicClock:
    """The monotonic clock the runtime paces on (a test gives a scripted clock instead).

    It learns how late its sleeps end: after the first :data:`LEARN_FIRST` sleeps and then
    every :data:`LEARN_SLEEPS` the spin becomes their 99th-percentile overshoot plus
    :data:`SPIN_MARGIN_NS` — never more than the spin the caller allows — so a thread whose
    wake-ups are precise (``--rt``) spins less than that.
    """

    #: sleeps before the first estimate of the overshoot, and between two later ones
    LEARN_FIRST, LEARN_SLEEPS = 64, 1024
    SPIN_MARGIN_NS = 5_000

    def __init__(self) -> None:
        self._overshoot_ns = array("q")
        self._learned_spin_ns: int | None = None

    @property
    def learned_spin_ns(self) -> int | None:
        """The spin learned from the last sleeps' overshoot (None until there were enough)."""
        return self._learned_spin_ns

    def now_ns(self) -> int:
        return time.monotonic_ns()

    def wait_until(self, deadline_ns: int, stop: threading.Event, spin_ns: int) -> bool:
        """Sleep until the spin before the deadline, spin the rest; True if stopped meanwhile.

        The spin is at most ``spin_ns`` (0: none), less once the clock has learned that its
        sleeps overshoot less.
        """
        if len(self._overshoot_ns) >= (self.LEARN_FIRST if self._learned_spin_ns is None else self.LEARN_SLEEPS):
            self._relearn()                    # before the sleep, not in the spin
        if spin_ns and self._learned_spin_ns is not None:
            spin_ns = min(spin_ns, self._learned_spin_ns)
        slept = False
        while (remaining := deadline_ns - time.monotonic_ns()) > spin_ns:
            if stop.is_set():
                return True
            time.sleep(min(remaining - spin_ns, SLEEP_SLICE_NS) / 1e9)
            slept = True
        if slept and spin_ns:
            self._overshoot_ns.append(spin_ns - (deadline_ns - time.monotonic_ns()))
        if stop.is_set():
            return True
        while time.monotonic_ns() < deadline_ns:
            pass
        return False

    def _relearn(self) -> None:
        # plain Python: a first np.percentile in a running loop would load code and grow the
        # process's memory in the middle of the run (seen as growth by the soak's verdict)
        o = sorted(self._overshoot_ns)
        self._learned_spin_ns = max(o[(99 * len(o)) // 100], 0) + self.SPIN_MARGIN_NS
        del self._overshoot_ns[:]


class Pacer:
    """Absolute-deadline pacing on the monotonic clock (``clock``, a :class:`MonotonicClock`).

    ``next()`` sleeps until the deadline ``t0 + n·ΔT`` of the next tick and
    returns ``(n, skipped)``: a tick that could only start more than half a
    period after its deadline is skipped — counted as a missed deadline, never
    run late in a burst with the next — and ``skipped`` lists the indices.  Period error (lateness of the wake-up
    against the deadline) and step time are recorded for every tick.
    """

    def __init__(self, t0_mono_ns: int, dt_ns: int, n_ticks: int, *,
                 spin_ns: int | None = None, stop: threading.Event | None = None, first_tick: int = 0,
                 clock: MonotonicClock | None = None):
        self.t0, self.dt, self.n_ticks = t0_mono_ns, dt_ns, n_ticks
        if clock is None:                  # the real clock: this thread paces
            clock = MonotonicClock()
            tight_timer_slack()
        self.clock = clock
        self.spin_ns = spin_for(dt_ns) if spin_ns is None else spin_ns
        self.stop = stop or threading.Event()
        self.n = first_tick               # a process that joins a running grid starts there
        self.missed = 0
        self.executed = 0
        #: per executed tick not yet folded (:meth:`fold`) into the histograms below
        self.period_error_ns = array("q")
        self.step_ns = array("q")
        self.tick_n = array("q")          #: index of every executed tick (period_error_ns, step_ns)
        self.missed_n = array("q")        #: missed deadlines so far, at every executed tick
        #: what the summary's percentiles come from: fixed memory however long the run
        self.period_error_hist, self.step_hist = LogHistogram(), LogHistogram()
        #: ticks skipped at the very end (the run was over before a next tick could run)
        self.trailing_skipped: list[int] = []
        self._work_start = 0
        #: (process CPU s, monotonic s) at the first tick: what the loop costs the machine
        self._cpu_start: tuple[float, float] | None = None

    def next(self) -> tuple[int, list[int]] | None:
        """Wait for the next tick; ``None`` when the run is over or stopped."""
        self.done()
        if self.n >= self.n_ticks or self.stop.is_set():
            return None
        clock = self.clock
        now = clock.now_ns()
        skipped = []
        deadline = self.t0 + self.n * self.dt
        if now > deadline + self.dt // 2:              # too late for this tick: skip to the next
            late = (now - deadline - self.dt // 2) // self.dt + 1
            skipped = list(range(self.n, min(self.n + late, self.n_ticks)))
            self.missed += len(skipped)
            self.n += late
            if self.n >= self.n_ticks:
                self.trailing_skipped = skipped
                return None
            deadline = self.t0 + self.n * self.dt
        if clock.wait_until(deadline, self.stop, self.spin_ns):   # sleep, then spin the last bit
            return None
        woke = clock.now_ns()
        if self._cpu_start is None:
            self._cpu_start = (time.process_time(), time.monotonic())
        self.period_error_ns.append(woke - deadline)
        self._work_start = woke
        n = self.n
        self.tick_n.append(n)
        self.missed_n.append(self.missed)
        self.executed += 1
        self.n += 1
        return n, skipped

    def done(self) -> None:
        """The tick's work is done: its step time ends here (recording after it is not counted)."""
        if self._work_start:
            self.step_ns.append(self.clock.now_ns() - self._work_start)
            self._work_start = 0

    def next_deadline_ns(self) -> int:
        """Monotonic deadline of the next tick."""
        return self.t0 + self.n * self.dt

    def fold(self, end: int) -> None:
        """Move the first ``end`` executed ticks' figures into the histograms (they are recorded)."""
        self.period_error_hist.add(np.array(self.period_error_ns[:end], dtype=np.int64))
        self.step_hist.add(np.array(self.step_ns[:end], dtype=np.int64))
        for a in (self.period_error_ns, self.step_ns, self.tick_n, self.missed_n):
            del a[:end]

    def summary(self) -> dict[str, Any]:
        """Counts, and p50/p99/max of period error and step time [µs] (within 1.2 %, tdpc_net.histogram)."""
        self.fold(len(self.step_ns))
        # a tick stopped before its step ended has a period error only
        self.period_error_hist.add(np.array(self.period_error_ns, dtype=np.int64))
        for a in (self.period_error_ns, self.tick_n, self.missed_n):
            del a[:]
        ticks = self.executed + self.missed
        return {
            "ticks": ticks, "missed_deadlines": self.missed,
            "missed_fraction": self.missed / ticks if ticks else 0.0,
            "period_error_us": self.period_error_hist.summary(1e-3),
            "step_us": self.step_hist.summary(1e-3),
            "cpu_share": cpu_share(self._cpu_start),
        }


def cpu_share(start: tuple[float, float] | None) -> float | None:
    """CPU seconds of the whole process (every thread) per second since ``start`` =
    (``time.process_time()``, ``time.monotonic()``): 1.0 is one core kept busy."""
    if start is None:
        return None
    wall = time.monotonic() - start[1]
    return (time.process_time() - start[0]) / wall if wall > 0 else None


def join_tick(t0_real_ns: int, dt_ns: int, now_real_ns: int, margin_ns: int = 20_000_000) -> int:
    """The first tick a process can still make: 0 before the grid starts, else the next
    one at least ``margin_ns`` ahead (a process restarted into a running run)."""
    if now_real_ns + margin_ns <= t0_real_ns:
        return 0
    return -(-(now_real_ns + margin_ns - t0_real_ns) // dt_ns)


def block_ticks(dt_ns: int) -> int:
    """Rows per recording block: 0.1 s of ticks (what a SIGKILL may lose)."""
    return max(1, 100_000_000 // dt_ns)
