"""The verdict of one soak run: which of the emulator's promises held (DESIGN §2.5).

A run passes when every check passes:

* ``stable`` — the run's ``stable`` metric (bounded and not growing, docs/metrics.md);
* ``passive`` — ``min_W_true_J ≥ −(passive_base_J + passive_rate_J_per_s · duration_s)``:
  the confirmed network energy may dip by numerical and estimator noise, which
  grows with the run (issue 2 measured ≈ −0.2 mJ/s of drift at ΔT = 1 ms with
  the paper's R1), so the bound grows with the duration;
* ``accounted`` — every message of both directions accounted for
  (sent = delivered + dropped by the profile + duplicates, end to end);
* ``processes`` — no process died or was killed, the run was not stopped early
  and the summary has no error;
* ``timing`` — every process missed at most ``missed_fraction_max`` of its
  deadlines and its p99 period error is at most ``period_error_p99_max_dt``·ΔT
  (a p99 wake-up later than a whole period: the process was not keeping time;
  ΔT/2 was tried and failed on this machine's noisy minutes with 0 missed
  deadlines, p99 5 ms at ΔT = 10 ms).

The bounds are deliberately looser than the pacing targets of the runtime
issue: a soak judges the emulator, and this machine's own floor (an empty loop
misses 0.1–0.4 % of 1 ms deadlines, docs/runtime.md) is not the emulator's fault.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Bounds:
    """What a soak run must stay within (see the module docstring)."""

    passive_base_J: float = 0.02
    passive_rate_J_per_s: float = 2e-4
    missed_fraction_max: float = 0.01
    period_error_p99_max_dt: float = 1.0

    def __post_init__(self) -> None:
        for name in ("passive_base_J", "passive_rate_J_per_s", "missed_fraction_max", "period_error_p99_max_dt"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value >= 0):
                raise ValueError(f"soak bound {name} = {value!r}: must be a number ≥ 0")

    def passive_bound_J(self, duration_s: float) -> float:
        """The lowest min W_true a run of ``duration_s`` may reach [J] (negative)."""
        return -(self.passive_base_J + self.passive_rate_J_per_s * duration_s)


def judge(summary: dict[str, Any], bounds: Bounds = Bounds()) -> dict[str, Any]:
    """Checks of one run's summary (as ``tdpc-net demo --json`` prints it): ``{check: (ok, why)}``."""
    checks: dict[str, tuple[bool, str]] = {}
    if "error" in summary:
        checks["processes"] = (False, str(summary["error"]))
        return {"passed": False, "checks": checks}
    duration = float(summary["duration_s"])
    checks["stable"] = (bool(summary["stable"]),
                        f"peak |v_m| {summary['peak_v_m_mps']:.3f}, |v_s| {summary['peak_v_s_mps']:.3f} m/s, "
                        f"growth {summary['v_growth_last_vs_second_quarter']:.2f}")
    bound = bounds.passive_bound_J(duration)
    checks["passive"] = (summary["min_W_true_J"] >= bound,
                         f"min W_true {summary['min_W_true_J']:.4f} J (bound {bound:.4f} J)")
    dirs = summary.get("network_directions", {})
    checks["accounted"] = (bool(dirs) and all(d["accounted"] for d in dirs.values()),
                           ", ".join(f"{k} {'ok' if d['accounted'] else 'NOT accounted'}" for k, d in dirs.items()))
    died = [e for e in summary.get("events", []) if "exited with status" in e or "killed" in e]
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
    return {"passed": all(c[0] for c in checks.values()), "checks": checks}
