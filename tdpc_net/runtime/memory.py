"""The memory of a run's processes: RSS sampled every second, its growth per hour (Linux /proc)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np


def rss_mib(pid: int) -> float | None:
    """Resident set size of a process [MiB] (Linux /proc), None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


class Memory:
    """RSS of every process of the run, sampled every second, and its growth per hour.

    The growth is the least-squares slope over the samples after the first
    quarter of the run (start-up: imports, first allocations), per process: a
    restarted one is ``<role>.K``.  No process keeps anything per tick once it is
    recorded (docs/runtime.md, "Memory")."""

    PERIOD_S = 1.0

    def __init__(self) -> None:
        self.samples: dict[str, list[tuple[float, float]]] = {}
        self._names: dict[int, str] = {}       # pid → the name its samples go under
        self._next = 0.0

    def sample(self, t_s: float, pids: dict[str, int]) -> None:
        if time.monotonic() < self._next:
            return
        self._next = time.monotonic() + self.PERIOD_S
        for role, pid in pids.items():
            if pid not in self._names:
                k = sum(name.split(".")[0] == role for name in self._names.values())
                self._names[pid] = role if k == 0 else f"{role}.{k}"
            if (rss := rss_mib(pid)) is not None:
                self.samples.setdefault(self._names[pid], []).append((t_s, rss))

    def summary(self, duration_s: float) -> dict[str, dict[str, float | None]]:
        out = {}
        for role, xs in self.samples.items():
            t, rss = np.array(xs).T
            late = t >= duration_s / 4
            slope = (float(np.polyfit(t[late], rss[late], 1)[0] * 3600)
                     if late.sum() >= 5 and np.ptp(t[late]) > 0 else None)
            out[role] = {"rss_first_mib": float(rss[0]), "rss_last_mib": float(rss[-1]),
                         "rss_max_mib": float(rss.max()), "growth_mib_per_h": slope, "samples": int(t.size)}
        return out
