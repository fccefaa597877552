"""Metrics of a run, computed from the per-tick columns of both sides.

Everything is packet-indexed (slot n on both sides, docs/design.md §1.2) except the
continuous-time energies, which each side integrates on its own clock.  The
definitions are in ``docs/metrics.md``; in short:

* ``W_true(n) = ΔT·Σ_{i≤n} f_m(i)·v_m(i) − ΔT·Σ_{i≤n served} f_s(i)·v_sd(i)`` with
  the environment's *true* f_s (the measured one where the sensor is perfect,
  ``[sensor]``) and the v_sd the slave really applied, over the slots a
  slave served (all of them, unless a slave process died);
* ``E_cont(t) = ∫₀ᵗ f_m v_m dτ − ∫₀ᵗ f_s v_sd dτ``, the physical energy the network
  has taken in, at every tick t_m = m·ΔT (master tick m and slave tick m: one
  grid) and at the end of the run; its minimum and when it occurred;
* ``passive``: both min W_true and min E_cont at or above the bound;
* ``stable``: bounded and not growing: every signal finite, ``max(|v_m|, |v_s|)
  ≤ stable_v_factor · amplitude + stable_v_floor_mps`` over the run, and the
  level of |v_m|, |v_s| over the last quarter of the run — its 99th percentile,
  so that a burst shorter than 1 % of a quarter (a transient after missed
  deadlines) does not decide — at most ``stable_growth_max`` times that over
  the second quarter (the first quarter is start-up).  It says nothing about
  passivity; the energies do.
* force transparency: ``f_m(n) − f_s(j)``, the force the operator feels
  (corrections included) against the measured force of slot j, the newest
  the master had at tick n (whose measurement, or wave, made f_md(n));
* the corrections of both sides: the master's f_PC, v_PC (Table I, the TDPN's
  α_m) and the slave's own v_PC (the TDPN's α_s); activations are the ticks
  with a correction, master's and slave's summed;
* contact and identification (docs/metrics.md): ``peak_impulse_N``, the largest
  step of the true f_s between two slots within :data:`IMPULSE_WINDOW_S` after a
  contact onset (in permanent contact: over the settled run); ``drift_m``, the
  mean |x_m − x_s| over the last second, slot by slot; ``contact_fraction``;
  ``theta_rel_error``, ‖θ − θ_true‖/‖θ_true‖ of the estimator's last θ against
  the exact ZOH model (:mod:`tdpc_net.identification`), None where the
  environment is not linear or the controller has no estimator.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .controllers import catalog
from .identification import THETA_FIELDS, has_true_model, rel_error, scenario_theta
from .simulator import SimResult


def _rms(x: np.ndarray) -> float:
    """RMS; NaN for an empty window (e.g. a run shorter than ``settle_s``), inf for a diverged one."""
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan


def _min0(x: np.ndarray) -> float:
    """Minimum over the run with the initial 0 included; NaN propagates."""
    return float(np.min(x, initial=0.0)) if x.size else 0.0


def _peak(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else 0.0


#: the band above which the slave's velocity counts as chatter [Hz]; the operator's command is 2 Hz
CHATTER_HZ = 5.0


def chatter(v: np.ndarray, dt_s: float, settle_s: float, cutoff_hz: float = CHATTER_HZ) -> float:
    """RMS of ``v`` above ``cutoff_hz`` over t ≥ ``settle_s`` [same unit as ``v``].

    A zero-phase 4th-order Butterworth high-pass (``sosfiltfilt``) over the whole
    run, so that its start-up transient falls before ``settle_s``; NaN when the
    settled window is empty or the cutoff is not below Nyquist.
    """
    from scipy.signal import butter, sosfiltfilt
    start = int(math.ceil(settle_s / dt_s - 1e-9))
    if cutoff_hz >= 0.5 / dt_s or v.size <= max(start, 27):      # sosfiltfilt needs 27 samples here
        return math.nan
    sos = butter(4, cutoff_hz, btype="highpass", fs=1.0 / dt_s, output="sos")
    return _rms(sosfiltfilt(sos, np.asarray(v, dtype=np.float64))[start:])


class StreamingChatter:
    """:func:`chatter` of a stream, in fixed memory: the zero-phase filter over overlapping blocks.

    Blocks of :attr:`BLOCK_S` are filtered (``sosfiltfilt``) with :attr:`PAD_S` of the
    signal on either side, and only their middle is kept; the run's first and last
    samples are filtered with the whole-run filter's own edge padding.  What a cut
    at PAD_S changes decays with the filter's slowest pole (e^{−ζω·PAD_S} = e^{−24} at
    5 Hz): the value agrees with :func:`chatter` to ~1e-9 relative (docs/metrics.md).
    A run shorter than one block and its pads is filtered whole, as :func:`chatter` does.
    """

    BLOCK_S = 8.0
    PAD_S = 2.0

    def __init__(self, dt_s: float, settle_s: float, cutoff_hz: float = CHATTER_HZ):
        self.dt_s, self.settle_s, self.cutoff_hz = dt_s, settle_s, cutoff_hz
        self.start = int(math.ceil(settle_s / dt_s - 1e-9))
        self.block = max(1, int(round(self.BLOCK_S / dt_s)))
        self.pad = max(27, int(round(self.PAD_S / dt_s)))      # sosfiltfilt pads 27 samples here
        self._buf = np.empty(0)
        self._buf0 = 0               #: the sample index of ``_buf[0]``
        self.done = 0                #: samples [0, done) are filtered and counted
        self.total = 0
        self._sumsq = 0.0
        self._count = 0
        self._sos = None

    def add(self, v: np.ndarray) -> None:
        """The next samples, in order."""
        self._buf = np.concatenate([self._buf, np.asarray(v, dtype=np.float64)])
        self.total += len(v)
        if self.cutoff_hz >= 0.5 / self.dt_s:
            self._buf = self._buf[-1:]
            self._buf0 = self.total - len(self._buf)
            return
        while self.total - self.done >= self.block + self.pad:
            self._filter(self.done, self.done + self.block, self.done + self.block + self.pad)

    def _filter(self, a: int, b: int, end: int) -> None:
        """Count samples [a, b), filtered over [a − pad, end) (from 0 at the run's start)."""
        from scipy.signal import butter, sosfiltfilt
        if self._sos is None:
            self._sos = butter(4, self.cutoff_hz, btype="highpass", fs=1.0 / self.dt_s, output="sos")
        lo = max(0, a - self.pad)
        y = sosfiltfilt(self._sos, self._buf[lo - self._buf0:end - self._buf0])[a - lo:b - lo]
        y = y[max(self.start - a, 0):]
        if y.size:
            self._sumsq += float(np.sum(np.square(y)))
            self._count += y.size
        self.done = b
        keep = max(0, b - self.pad)
        self._buf, self._buf0 = self._buf[keep - self._buf0:], keep

    def value(self) -> float:
        """The chatter of everything added [same unit as the samples]; NaN as :func:`chatter`."""
        if self.cutoff_hz >= 0.5 / self.dt_s or self.total <= max(self.start, 27):
            return math.nan
        if self.done < self.total:
            self._filter(self.done, self.total, self.total)
        return math.sqrt(self._sumsq / self._count) if self._count else math.nan


def _served(result: SimResult) -> np.ndarray:
    """Slave ticks that served a slot the master had produced (a stopped run may differ)."""
    n = result.slave["n"]
    return (n >= 0) & (n < len(result.master["n"]))


def network_energy(result: SimResult) -> tuple[np.ndarray, np.ndarray]:
    """(slots, W_true) for every slot the slave applied within the run."""
    M, S = result.master, result.slave
    dt = result.scenario.timing.dt_s
    served = _served(result)
    slots = S["n"][served]
    E_s = dt * np.cumsum(S["f_s_true_N"][served] * S["v_sd_mps"][served])
    # every master tick up to the slot, served or not: a packet that a killed slave never
    # applied still took its energy at the master port
    E_m = dt * np.cumsum(M["f_m_N"] * M["v_m_mps"])[slots]
    return slots, E_m - E_s


def continuous_energy(result: SimResult) -> tuple[np.ndarray, np.ndarray]:
    """(ticks, E_cont) at every tick both sides ran, then the run's end (tick n_ticks).

    Master tick m and slave tick m are the same instant t_m = m·ΔT, and each row
    holds its port's ∫ up to t_m (``E_m_cont_J``, ``E_s_cont_J``); the end of the
    run is the plants' final energies.
    """
    M, S = result.master, result.slave
    n = min(len(M["E_m_cont_J"]), len(S["E_s_cont_J"]))
    ticks = np.arange(n + 1)
    E = np.append(M["E_m_cont_J"][:n] - S["E_s_cont_J"][:n], result.final_E_m_cont_J - result.final_E_s_cont_J)
    return ticks, E


def lowest(ticks: np.ndarray, E: np.ndarray, dt_s: float) -> tuple[float, float]:
    """(the minimum of E with the initial 0 included, its time [s]); a NaN in E is the minimum."""
    i = int(np.argmin(E)) if E.size else 0          # argmin finds the first NaN, if any
    if not E.size or E[i] >= 0.0:
        return 0.0, 0.0
    return float(E[i]), float(ticks[i] * dt_s)


def lower(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    """Of two (minimum, time) pairs, the lower one; a NaN is lower than any number (it fails the verdict)."""
    return a if math.isnan(a[0]) or not b[0] < a[0] else b


def passivity(*, min_W_true_J: float, min_E_cont_J: float, bound_J: float) -> dict[str, Any]:
    """The ``passive`` verdict on both energies, each one's part, and whether the two disagree.

    A NaN fails (``≥`` is false).  ``energies_disagree``: the two minima differ by more
    than the bound's size — the sampled ledger and the physics tell different stories.
    """
    sampled_ok, continuous_ok = bool(min_W_true_J >= bound_J), bool(min_E_cont_J >= bound_J)
    return {"passive": sampled_ok and continuous_ok, "passive_W_true": sampled_ok,
            "passive_E_cont": continuous_ok,
            "energies_disagree": not abs(min_W_true_J - min_E_cont_J) <= -bound_J}


def energies_below(summary: dict[str, Any]) -> list[str]:
    """The energies of a summary's ``passive`` that fell below the bound: ``W_true``, ``E_cont``."""
    return [name for name, key in (("W_true", "passive_W_true"), ("E_cont", "passive_E_cont"))
            if not summary.get(key)]


#: the percentile of |v| that stands for a quarter's level in ``stable``
LEVEL_PERCENTILE = 99.0


def _level(x: np.ndarray) -> float:
    return float(np.percentile(np.abs(x), LEVEL_PERCENTILE)) if x.size else 0.0


def _quarter_levels(*cols: np.ndarray) -> tuple[float, float]:
    """The level (99th percentile of |x|) over the second and over the last quarter of the run."""
    n = min(len(c) for c in cols)
    q = max(n // 4, 1)
    second = max(_level(c[q:2 * q]) for c in cols)
    last = max(_level(c[n - q:n]) for c in cols)
    return second, last


def passive_bound_J(E_in_m_J: float, *, floor_J: float, fraction: float) -> float:
    """The lowest min W_true a passive run may reach: −max(floor, fraction·E_in_m) (docs/metrics.md)."""
    return -max(floor_J, fraction * E_in_m_J)


def run_keys(sc: Any, *, profile: str | None, playout_ticks: int) -> dict[str, Any]:
    """The summary's first keys: what the run was."""
    return {"controller": sc.controller.name, "dt_s": sc.timing.dt_s, "tf_s": sc.delay.tf_s, "tb_s": sc.delay.tb_s,
            "duration_s": sc.n_ticks * sc.timing.dt_s, "profile": profile, "playout_ticks": playout_ticks}


@np.errstate(over="ignore", invalid="ignore")   # a diverged run's figures are inf or NaN: said, not warned
def compute(result: SimResult) -> dict[str, Any]:
    """The summary of ``tdpc-net simulate --json`` (without ``wall_s``)."""
    sc = result.scenario
    M, S = result.master, result.slave
    slots, W_true = network_energy(result)
    served = _served(result)
    v_s, f_s = S["v_s_mps"][served], S["f_s_true_N"][served]
    v_m_at, f_hat_at = M["v_m_mps"][slots], M["f_hat_N"][slots]
    settled = slots * sc.timing.dt_s >= sc.metrics.settle_s
    spec = catalog.info(sc.controller.name)
    f_err, f_err_settled = _force_errors(result)
    min_W = _min0(M["W_plus_J"])
    E_in_m = float(M["E_in_m_J"][-1]) if len(M["E_in_m_J"]) else 0.0
    bound = passive_bound_J(E_in_m, floor_J=sc.metrics.passive_floor_J, fraction=sc.metrics.passive_fraction)
    if spec.slave_observer:                          # e.g. the TDPN: an observer on each side
        min_W = min(min_W, _min0(S["W_slave_J"]))
    min_E_cont, t_min_E_cont = lowest(*continuous_energy(result), sc.timing.dt_s)
    return {
        **run_keys(sc, profile=result.profile, playout_ticks=result.playout_ticks),
        "round_trip_ticks": int(np.median(M["horizon"][len(M["horizon"]) // 2:])),
        **_stability(result),
        "min_W_J": min_W,
        "final_W_J": float(M["W_plus_J"][-1]),
        "min_W_true_J": _min0(W_true),
        "E_in_m_J": E_in_m,
        "passive_bound_J": bound,
        **passivity(min_W_true_J=_min0(W_true), min_E_cont_J=min_E_cont, bound_J=bound),
        "final_W_true_J": float(W_true[-1]) if W_true.size else 0.0,
        "min_E_cont_J": min_E_cont,
        "min_E_cont_t_s": t_min_E_cont,
        "final_E_cont_J": float(result.final_E_m_cont_J - result.final_E_s_cont_J),
        "final_E_m_cont_J": float(result.final_E_m_cont_J),
        "final_E_s_cont_J": float(result.final_E_s_cont_J),
        "rms_track_mps": _rms(v_s - v_m_at),
        "rms_track_settled_mps": _rms((v_s - v_m_at)[settled]),
        "rms_f_pred_N": _rms(f_hat_at - f_s) if spec.predicts else math.nan,
        "rms_f_pred_settled_N": _rms((f_hat_at - f_s)[settled]) if spec.predicts else math.nan,
        "rms_force_transparency_N": _rms(f_err),
        "rms_force_transparency_settled_N": _rms(f_err_settled),
        "chatter_mps": chatter(S["v_s_mps"], sc.timing.dt_s, sc.metrics.settle_s),
        **_contact(result),
        "theta_rel_error": theta_error(result),
        "peak_f_pc_N": _peak(M["f_pc_N"]),
        "peak_v_pc_mps": max(_peak(M["v_pc_mps"]), _peak(S["v_pc_slave_mps"])),
        "pc_activations": int(np.sum(M["case"] >= 1)) + int(np.sum(S["v_pc_slave_mps"] != 0.0)),
        **_cases(M),
        "network": dict(result.counts),
    }


def _force_errors(result: SimResult) -> tuple[np.ndarray, np.ndarray]:
    """Force transparency: f_m(n) against the f_s of the slot that made f_md(n); whole run, settled."""
    sc, M, S = result.scenario, result.master, result.slave
    s_n = np.asarray(S["n"]).astype(np.int64)
    f_s_slot = np.full(int(s_n.max(initial=-1)) + 1, np.nan)     # by slot: a dead slave leaves a gap
    f_s_slot[s_n[s_n >= 0]] = S["f_s_true_N"][s_n >= 0]
    made_by = np.asarray(M["W_true_n"]).astype(np.int64) + 1
    shown = (made_by >= 0) & (made_by < len(f_s_slot)) & ~M["safe"].astype(bool)
    f_err = M["f_m_N"][shown] - f_s_slot[made_by[shown]]
    known = np.isfinite(f_err)                      # a NaN: that slot's row died with its slave
    return f_err[known], f_err[known & (M["t_s"][shown] >= sc.metrics.settle_s)]


#: record fields that may be non-finite without the run diverging: the raw prediction before its saturation
#: (a long horizon of a diverged ARX model; the saturation then predicts nothing, :mod:`tdpc_net.controllers.predictor`),
#: and the hand force, NaN where an external device does not measure it (docs/devices.md)
NOT_MOTION = frozenset({"f_hat_raw_N", "f_h_N"})
#: how long after a contact onset a force step counts as its impulse [s]
IMPULSE_WINDOW_S = 0.1
#: the window of ``drift_m``, at the end of the run [s]
DRIFT_WINDOW_S = 1.0


def _contact(result: SimResult) -> dict[str, Any]:
    """``peak_impulse_N``, ``drift_m`` and ``contact_fraction`` (docs/metrics.md)."""
    sc, M, S = result.scenario, result.master, result.slave
    dt = sc.timing.dt_s
    served = _served(result)
    slots = S["n"][served]
    contact = S["contact"][served].astype(bool)
    f = S["f_s_true_N"][served]
    step = np.abs(np.diff(f, prepend=f[:1]))
    onsets = np.flatnonzero(contact[1:] & ~contact[:-1]) + 1
    if contact.size and contact.all():               # permanent contact: the settled run
        window = slots * dt >= sc.metrics.settle_s
    else:
        window = np.zeros(contact.size, dtype=bool)
        span = max(1, int(round(IMPULSE_WINDOW_S / dt)))
        for i in onsets:
            window[i:i + span] = True
    last = slots > (slots.max() if slots.size else 0) - round(DRIFT_WINDOW_S / dt)
    drift = np.abs(M["x_m_m"][slots] - S["x_s_m"][served])[last]
    return {"peak_impulse_N": float(np.max(step[window])) if np.any(window) else 0.0,
            "drift_m": float(np.mean(drift)) if drift.size else math.nan,
            "contact_fraction": float(np.mean(contact)) if contact.size else 0.0,
            "contact_onsets": int(onsets.size)}


def theta_error(result: SimResult) -> float | None:
    """‖θ − θ_true‖/‖θ_true‖ of the last θ; None without an estimator or a linear environment."""
    sc, M, S = result.scenario, result.master, result.slave
    if not has_true_model(sc) or not len(M["n"]):
        return None
    K = float(S["K_env_Npm"][-1]) if len(S["m"]) else sc.environment.K
    return rel_error([float(M[f][-1]) for f in THETA_FIELDS], scenario_theta(sc, K))


def command_amplitude(result: SimResult) -> float:
    """The scale of the operator's command: the paper sine's ``a``, or the recorded peak |v_cmd| of any other.

    From the records, so that a recording's metrics need no trajectory file (docs/metrics.md).
    """
    op = result.scenario.operator
    if op.excitation == "sine":
        return op.amplitude_mps
    v_cmd = result.master["v_cmd_mps"]
    return float(np.max(np.abs(v_cmd))) if len(v_cmd) else 0.0


def _stability(result: SimResult) -> dict[str, Any]:
    """``stable``: bounded and not growing (docs/metrics.md), with the figures that decide it."""
    sc, M, S = result.scenario, result.master, result.slave
    peak_v_m, peak_v_s = _peak(M["v_m_mps"]), _peak(S["v_s_mps"])
    a = command_amplitude(result)
    bound = sc.metrics.stable_v_factor * a + sc.metrics.stable_v_floor_mps
    finite = all(bool(np.all(np.isfinite(col))) for name, col in (*M.items(), *S.items())
                 if name not in NOT_MOTION)
    final_E_cont = result.final_E_m_cont_J - result.final_E_s_cont_J
    second, last = _quarter_levels(M["v_m_mps"], S["v_s_mps"])
    growth = last / max(second, a, 1e-12)
    stable = (finite and math.isfinite(final_E_cont) and max(peak_v_m, peak_v_s) <= bound
              and growth <= sc.metrics.stable_growth_max)
    return {"stable": bool(stable), "peak_v_m_mps": peak_v_m, "peak_v_s_mps": peak_v_s,
            "stable_v_bound_mps": bound, "v_growth_last_vs_second_quarter": float(growth)}


def _cases(M: dict[str, np.ndarray]) -> dict[str, Any]:
    """How often each rule acted, and the lowest W⁺ each Table I row alone would leave."""
    case = M["case"]
    counts: dict[str, int] = {str(c): int(np.sum(case == c)) for c in range(1, 7)}
    counts["clipped_negative_alpha"] = int(np.sum(M["clipped"]))
    counts["unmatched_negative_W"] = int(np.sum(case == -1))
    counts["guarded"] = int(np.sum(M["guarded"]))
    residual = {str(c): (float(np.min(M["W_table_J"][case == c])) if np.any(case == c) else None)
                for c in range(1, 7)}
    return {"case_counts": counts, "case_min_residual_W_J": residual}
