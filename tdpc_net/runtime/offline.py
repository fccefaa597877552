"""Offline runs: the simulator on a scenario (and a profile), timed, summarised, optionally recorded.

``tdpc-net simulate``, ``paper`` and ``compare`` (offline cells and sweeps) run
through :func:`run_timed` (``paper`` through :func:`run_timed_many`, its runs side by
side on the machine's cores); :func:`print_metrics` is the human-readable summary.
"""

from __future__ import annotations

import io
import math
import os
import secrets
import time
from contextlib import ExitStack, redirect_stdout
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from tdpc_net import metrics, profiles
from tdpc_net.controllers.predictor import linear_filter
from tdpc_net.profiles import Profile
from tdpc_net.scenario import Scenario
from tdpc_net.simulator import simulate, with_profile_delays


def run_timed(scenario: Scenario, profile: Profile | None = None, *,
              save: Path | None = None, scenario_name: str = "paper") -> dict[str, Any]:
    """Simulate and summarise; ``wall_s`` is the simulation's own wall time.

    With ``save``, the run is also written as a Rerun recording (the layout of
    a real-time run's, :mod:`tdpc_net.io.entities`), named by its profile,
    controller and ΔT, ``scenario_name`` among its properties.
    """
    linear_filter()                   # scipy's one-time import is not the simulation's time
    t0 = time.perf_counter()
    result = simulate(scenario, profile=profile)
    wall = time.perf_counter() - t0
    out = metrics.compute(result)
    out["wall_s"] = wall
    out["real_time_factor"] = out["duration_s"] / wall if wall > 0 else math.inf
    if save is not None:
        from tdpc_net.analysis import offline_run
        save.parent.mkdir(parents=True, exist_ok=True)
        rec_id = f"sim-{save.stem}-{secrets.token_hex(3)}"
        offline_run.save_result(result, save, recording_id=rec_id, summary=out,
                                summary_md=as_markdown(print_metrics, out), scenario_name=scenario_name)
        out["recording"] = str(save)
        out["recording_id"] = rec_id
    return out


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS says)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def run_timed_many(runs: Sequence[tuple[Scenario, Path | None]], *, jobs: int,
                   finished: Callable[[int], None] = lambda i: None) -> list[dict[str, Any]]:
    """:func:`run_timed` of each (scenario, save), on up to ``jobs`` processes; the results in order.

    The runs are independent and deterministic, so the results are those of one run
    after another; only ``wall_s`` (and the real-time factor) is each process's own.
    ``finished(i)`` is called as run ``i`` is taken, in order.
    """
    if jobs < 1:
        raise ValueError(f"jobs = {jobs}: must be at least 1")
    with ExitStack() as stack:
        if jobs == 1 or len(runs) <= 1:
            results: Iterable[dict[str, Any]] = (run_timed(scenario, save=save) for scenario, save in runs)
        else:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor
            # spawned, not forked: a worker starts from a clean interpreter whatever threads this one has
            pool = stack.enter_context(ProcessPoolExecutor(max_workers=min(jobs, len(runs)),
                                                           mp_context=multiprocessing.get_context("spawn")))
            futures = [pool.submit(run_timed, scenario, save=save) for scenario, save in runs]
            results = (future.result() for future in futures)
        out = []
        for i, m in enumerate(results):
            out.append(m)
            finished(i)
        return out


def with_profile(scenario: Scenario, name: str | None) -> tuple[Scenario, Profile | None]:
    """Load a profile and record its initial base delays as the scenario's Tf, Tb."""
    if name is None:
        return scenario, None
    prof = profiles.load(name)
    return with_profile_delays(scenario, prof), prof


def print_metrics(m: dict[str, Any]) -> None:
    """The human-readable summary of an offline run's metrics."""
    cc = m["case_counts"]
    print(f"controller      {m['controller']}   (k = {m['round_trip_ticks']} ticks, "
          f"playout D = {m['playout_ticks']})")
    print(f"stable          {'yes' if m['stable'] else 'NO'}  (peak |v_m| {m['peak_v_m_mps']:.3f}, "
          f"|v_s| {m['peak_v_s_mps']:.3f}, bound {m['stable_v_bound_mps']:.3f} m/s)")
    print(f"observer W⁺     min {m['min_W_J']:.5f} J, final {m['final_W_J']:.5f} J")
    print(f"true W          min {m['min_W_true_J']:.5f} J, final {m['final_W_true_J']:.5f} J")
    print(f"continuous E    min {m['min_E_cont_J']:.5f} J at {m['min_E_cont_t_s']:.2f} s, "
          f"final {m['final_E_cont_J']:.5f} J "
          f"(master port {m['final_E_m_cont_J']:.4f}, slave port {m['final_E_s_cont_J']:.4f})")
    print(passive_line(m))
    print(f"tracking        rms {m['rms_track_mps']:.4f} m/s "
          f"({m['rms_track_settled_mps']:.4f} after start-up)")
    if m["rms_f_pred_N"] == m["rms_f_pred_N"]:           # NaN: the controller predicts nothing
        print(f"prediction      rms {m['rms_f_pred_N']:.4f} N ({m['rms_f_pred_settled_N']:.4f} after start-up)")
    print(f"transparency    rms f_m − f_s {m['rms_force_transparency_N']:.4f} N "
          f"({m['rms_force_transparency_settled_N']:.4f} after start-up)")
    print(f"chatter         rms v_s above 5 Hz {m['chatter_mps']:.4f} m/s (after start-up)")
    print(f"corrections     peak f_PC {m['peak_f_pc_N']:.3f} N, peak v_PC {m['peak_v_pc_mps']:.3f} m/s, "
          f"{m['pc_activations']} ticks")
    print(contact_line(m))
    print("Table I         " + ", ".join(f"case {c}: {cc[c]}" for c in "123456")
          + f"; clipped α: {cc['clipped_negative_alpha']}; W<0 no row: {cc['unmatched_negative_W']};"
          f" guarded: {cc['guarded']}")


def passive_line(m: dict[str, Any]) -> str:
    """The passivity verdict on both energies (docs/metrics.md), one line of both summaries."""
    bound = f"the bound {m['passive_bound_J']:.5f} J"
    if m["passive"]:
        text = f"yes  (min W_true and min E_cont above {bound})"
    else:
        text = f"NO  ({' and '.join(metrics.energies_below(m))} below {bound})"
    if m["energies_disagree"]:
        text += (f"; the sampled and the continuous energy disagree: their minima "
                 f"{m['min_W_true_J']:.5f} and {m['min_E_cont_J']:.5f} J")
    return f"passive         {text}"


def contact_line(m: dict[str, Any]) -> str:
    """Contact, drift and identification (docs/metrics.md), one line of both summaries."""
    theta = m.get("theta_rel_error")
    ident = "no estimator or a nonlinear environment" if theta is None else f"{theta:.3g}"
    return (f"contact         {m['contact_fraction']:.0%} of the run, {m['contact_onsets']} onsets, "
            f"peak impulse {m['peak_impulse_N']:.3f} N; drift {m['drift_m'] * 1e3:.2f} mm; "
            f"θ error {ident}")


def as_markdown(printer: Callable[[dict[str, Any]], None], summary: dict[str, Any]) -> str:
    """A summary as the command prints it, as a Markdown document (the recording's ``/run/summary.md``)."""
    text = io.StringIO()
    with redirect_stdout(text):
        printer(summary)
    return "```\n" + text.getvalue() + "```\n"
