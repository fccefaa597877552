"""The verdict of one soak run: which of the emulator's promises held (docs/design.md §2.5).

A run passes when every check passes:

* ``stable`` — the run's ``stable`` metric (bounded and not growing, docs/metrics.md);
* ``passive`` — ``min_W_true_J`` and ``min_E_cont_J`` both ``≥ −max(passive_floor_J,
  passive_fraction · E_in_m_J)``: neither the confirmed, sampled network energy nor
  the physical, continuous-time one may dip by more than 1 mJ or 1 % of the energy
  the operator put into the master port, whichever is larger — the rule of the
  ``passive`` metric (docs/metrics.md); the reason says which fell below;
* ``accounted`` — every message of both directions accounted for
  (sent = delivered + dropped by the profile + duplicates, end to end);
* ``processes`` — no process died, was killed, lost its liveliness or was
  restarted (the launcher's ``fault:`` events), the run was not stopped early
  and the summary has no error;
* ``memory`` — no paced process (master, slave, relay) grew its resident
  memory faster than ``rss_growth_mib_per_h_max`` (least-squares slope after
  the first quarter of the run, sampled every second by the launcher; a run
  too short for five such samples is not judged on it).  By design no process
  keeps anything per tick once it is recorded: percentiles come from fixed-size
  histograms (:mod:`tdpc_net.histogram`), and the launcher computes the summary
  as the records stream in (:mod:`tdpc_net.analysis.run_summary`).  The
  launcher's growth is reported, not judged: it polls every 5 s, so its
  start-up allocations (the first blocks' Rerun batches, scipy's filter at the
  first chatter block) land after the first quarter of a short run (+12 GB/h
  "growth" over 15 s); over 10 minutes at 1 kHz it grew +32 MiB/h
  (docs/runtime.md, "Memory");
* ``timing`` — every process missed at most ``missed_fraction_max`` of its
  deadlines and its p99 period error is at most ``period_error_p99_max_dt``·ΔT
  (a p99 wake-up later than a whole period: the process was not keeping time;
  ΔT/2 was tried and failed in a shared machine's noisy minutes with no missed
  deadline, docs/runtime.md "Soak").

The bounds are deliberately looser than the pacing targets of
``tdpc-net bench --realtime``: a soak judges the emulator, and the machine's own floor (what an empty
loop misses, ``bench --realtime``'s ``bare_loop_1ms``; docs/runtime.md) is not the emulator's fault.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..metrics import energies_below, passive_bound_J

#: (profile, controller, check) → why that check may legitimately fail there.  Each entry is
#: measured and reproduced offline (``tests/test_soak.py``); the soak report marks such a
#: failure "FAIL (known)" with the reason, and it does not fail the soak.
KNOWN_LIMITS: dict[tuple[str, str, str], str] = {}


def known_limits(profile: str, controller: str) -> dict[str, str]:
    """The checks that may legitimately fail for this profile and controller, with why."""
    return {check: why for (p, c, check), why in KNOWN_LIMITS.items() if (p, c) == (profile, controller)}


@dataclass(frozen=True)
class Bounds:
    """What a soak run must stay within (see the module docstring)."""

    passive_floor_J: float = 1e-3
    passive_fraction: float = 0.01
    missed_fraction_max: float = 0.01
    period_error_p99_max_dt: float = 1.0
    rss_growth_mib_per_h_max: float = 256.0

    def __post_init__(self) -> None:
        for name in ("passive_floor_J", "passive_fraction", "missed_fraction_max", "period_error_p99_max_dt",
                     "rss_growth_mib_per_h_max"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value >= 0):
                raise ValueError(f"soak bound {name} = {value!r}: must be a number ≥ 0")

    def passive_bound_J(self, E_in_m_J: float) -> float:
        """The lowest min W_true a run whose operator put ``E_in_m_J`` into the master port may reach [J]."""
        return passive_bound_J(E_in_m_J, floor_J=self.passive_floor_J, fraction=self.passive_fraction)


def judge(summary: dict[str, Any], bounds: Bounds = Bounds(), known: dict[str, str] | None = None) -> dict[str, Any]:
    """Checks of one run's summary (as ``tdpc-net demo --json`` prints it).

    Returns ``passed`` (every check held), ``checks`` (``{check: (ok, why)}``),
    ``known`` (the failed checks that are known limits, with why: see
    :data:`KNOWN_LIMITS`) and ``as_expected`` (every failed check is known).
    """
    checks: dict[str, tuple[bool, str]] = {}
    if "error" in summary:
        checks["processes"] = (False, str(summary["error"]))
        return {"passed": False, "as_expected": False, "checks": checks, "known": {}}
    def num(key: str) -> float:          # a summary read back from JSON has null for a missing number
        return math.nan if summary.get(key) is None else float(summary[key])

    checks["stable"] = (bool(summary["stable"]),
                        f"peak |v_m| {num('peak_v_m_mps'):.3f}, |v_s| {num('peak_v_s_mps'):.3f} m/s, "
                        f"growth {num('v_growth_last_vs_second_quarter'):.2f}")
    bound = bounds.passive_bound_J(num("E_in_m_J"))
    below = [name for name, key in (("W_true", "min_W_true_J"), ("E_cont", "min_E_cont_J"))
             if not num(key) >= bound]                  # a missing energy is no pass
    checks["passive"] = (not below,
                         f"min W_true {num('min_W_true_J'):.4f} J, min E_cont {num('min_E_cont_J'):.4f} J "
                         f"at {num('min_E_cont_t_s'):.1f} s (bound {bound:.4f} J)"
                         + (f": {' and '.join(below)} below" if below else ""))
    dirs = summary.get("network_directions", {})
    checks["accounted"] = (bool(dirs) and all(d["accounted"] for d in dirs.values()),
                           ", ".join(f"{k} {'ok' if d['accounted'] else 'NOT accounted'}" for k, d in dirs.items()))
    died = [e for e in summary.get("events", [])
            if e.startswith(("fault:", "the run ends")) or "exited with" in e or "killed" in e]
    checks["processes"] = (not died and not summary.get("stopped_early"),
                           "; ".join(died) or ("stopped early" if summary.get("stopped_early") else "all ran to the end"))
    dt_us = float(summary["dt_s"]) * 1e6
    worst = []
    ok = True
    for role, t in (summary.get("timing") or {}).items():
        if not t:
            ok = False
            worst.append(f"{role}: no timing")
            continue
        frac, p99 = t["missed_fraction"], t["period_error_us"]["p99"]
        ok &= frac <= bounds.missed_fraction_max and p99 <= bounds.period_error_p99_max_dt * dt_us
        worst.append(f"{role} missed {100 * frac:.2f} %, p99 {p99:.0f} µs")
    checks["timing"] = (ok and bool(worst), "; ".join(worst) or "no timing")
    memory = summary.get("memory") or {}
    growth = {r: m["growth_mib_per_h"] for r, m in memory.items()}
    judged = {r: g for r, g in growth.items() if r != "launcher" and g is not None}
    too_fast = {r: g for r, g in judged.items() if g > bounds.rss_growth_mib_per_h_max}
    checks["memory"] = (not too_fast,
                        ", ".join(f"{r} {'—' if g is None else f'{g:+.0f}'} MiB/h" for r, g in growth.items())
                        + (f" (bound {bounds.rss_growth_mib_per_h_max:g})" if judged else
                           " (run too short to judge)"))
    failed_known = {k: why for k, why in (known or {}).items() if k in checks and not checks[k][0]}
    return {"passed": all(c[0] for c in checks.values()), "checks": checks, "known": failed_known,
            "as_expected": all(ok or k in failed_known for k, (ok, _) in checks.items())}


def verdict_text(summary: dict[str, Any]) -> str:
    """The run's verdict in a few words: stable and passive, or what it was not."""
    if "error" in summary:
        return f"error: {summary['error']}"
    failed = [] if summary.get("stable") else ["not stable"]
    if not summary.get("passive"):
        failed.append(f"not passive ({' and '.join(energies_below(summary)) or 'energy'} below the bound)")
    dirs = summary.get("network_directions") or {}
    failed += [f"{d} not accounted" for d, x in dirs.items() if not x.get("accounted", True)]
    return "; ".join(failed) if failed else "stable and passive" + (", every message accounted" if dirs else "")
