"""``tdpc-net compare``: the controllers side by side on the same network, operator and environment.

Every scenario × profile × controller is one run — offline through the simulator (the
default) or in real time as a three-process demo (``--realtime``, exactly as
``tdpc-net soak`` runs them) — with one ``.rrd`` per cell in ``--out`` and a
Markdown table per profile: stability, passivity, the lowest confirmed network
energy W_true, the final continuous energy, rms tracking (v_s − v_m), rms force
transparency (f_md − the f_s that made it), peak corrections f_PC and v_PC,
how many ticks corrected, the largest force step at a contact onset, the
position drift and the identification error (docs/metrics.md).  A table per
scenario and profile; the same figures go to ``<report>.json``.

``--sweep KEY=V1,V2,…`` (offline only) repeats the matrix over one scenario
parameter (any ``section.key``, or ``round_trip_s``: constant delays, split
evenly between the directions) and draws where each controller stays stable
and passive: ``<report>.svg``, a cell per controller and value.
"""

from __future__ import annotations

import argparse
import logging
import math
import threading
import time
from pathlib import Path
from typing import Any

from tdpc_net import profiles
from tdpc_net.scenario import Scenario, ScenarioError, check_history

from . import exit_status, runfiles, signals, soak
from .offline import run_timed, with_profile
from .outputs import output_file, output_folder

log = logging.getLogger("tdpc_net.compare")

#: (heading, summary key, format) of the table's columns after "controller"
COLUMNS = (
    ("stable", "stable", "yes/no"),
    ("passive", "passive", "yes/no"),
    ("min W_true J", "min_W_true_J", "+.4f"),
    ("min E_cont J", "min_E_cont_J", "+.4f"),
    ("final E_cont J", "final_E_cont_J", "+.4f"),
    ("rms v_s − v_m m/s", "rms_track_mps", ".4f"),
    ("rms f_m − f_s N", "rms_force_transparency_N", ".4f"),
    ("chatter m/s", "chatter_mps", ".4f"),
    ("peak f_PC N", "peak_f_pc_N", ".3f"),
    ("peak v_PC m/s", "peak_v_pc_mps", ".3f"),
    ("activations", "pc_activations", "d"),
    ("peak impulse N", "peak_impulse_N", ".3f"),
    ("drift mm", "drift_mm", ".2f"),
    ("θ error", "theta_rel_error", ".3g"),
)
#: the sweep's own parameter: a constant round trip, half each way
ROUND_TRIP = "round_trip_s"


def _fmt(value: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—" if value is None else str(value)
    if fmt == "yes/no":
        return "yes" if value else "**no**"
    if isinstance(value, float) and abs(value) >= 1e4:      # a run that diverged: its order, not its digits
        return format(value, ".1e")
    return format(value, fmt)


def cell_offline(scenario: Scenario, profile: str | None, save: Path | None = None, *,
                 scenario_name: str = "paper") -> dict[str, Any]:
    """One offline cell: the simulator through the profile's sampler (or the scenario's
    constant delays), recorded to ``save`` if given."""
    sc, prof = with_profile(scenario, profile)
    return run_timed(sc, prof, save=save, scenario_name=scenario_name)


def markdown(rows: list[dict[str, Any]], *, mode: str, duration_s: float, dt_s: float) -> str:
    """One table per scenario and profile, a row per controller (the heading names the scenario when
    there are several; each scenario's own duration and ΔT are in its rows' summaries)."""
    out = [f"Mode: {mode}, {duration_s:g} s per run, ΔT = {dt_s * 1e3:g} ms.", ""]
    several = len({r["scenario"] for r in rows}) > 1
    for scen, prof in dict.fromkeys((r["scenario"], r["profile"]) for r in rows):
        first = next(r["summary"] for r in rows if (r["scenario"], r["profile"]) == (scen, prof))
        heading = (f"### {scen}, {prof} ({first.get('duration_s', duration_s):g} s, "
                   f"ΔT = {first.get('dt_s', dt_s) * 1e3:g} ms)") if several else f"### {prof}"
        out += [heading, "",
                "| controller | " + " | ".join(h for h, _, _ in COLUMNS) + " |",
                "|---|" + "---|" * len(COLUMNS)]
        for r in (r for r in rows if (r["scenario"], r["profile"]) == (scen, prof)):
            s = r["summary"]
            if "error" in s:
                out.append(f"| {r['controller']} | " + f"error: {s['error']}".replace("|", "\\|")
                           + " |" * len(COLUMNS))
                continue
            out.append(f"| {r['controller']} | "
                       + " | ".join(_fmt(s.get(k), f) for _, k, f in COLUMNS) + " |")
        out.append("")
    return "\n".join(out)


def _sweep_cell(base: Scenario, key: str, value: float, profile: str, save: Path | None) -> dict[str, Any]:
    """One sweep value; a round trip replaces the profile by constant delays."""
    if key == ROUND_TRIP:
        return cell_offline(base.with_overrides({"delay.tf_s": value / 2, "delay.tb_s": value / 2}), None, save)
    return cell_offline(base.with_overrides({key: value}), profile, save)


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """``KEY=V1,V2,…`` → (key, values); the key is checked against the scenario."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not values.strip():
        raise ScenarioError(f"--sweep {text!r}: expected KEY=V1,V2,… (e.g. environment.K=1,5,20)")
    try:
        vals = [float(v) for v in values.split(",") if v.strip()]
    except ValueError:
        raise ScenarioError(f"--sweep {text!r}: the values must be numbers") from None
    if len(vals) < 2:
        raise ScenarioError(f"--sweep {text!r}: give at least two values")
    if key != ROUND_TRIP:
        Scenario().with_overrides({key: vals[0]})       # names the key if it is unknown
    elif min(vals) < 0:
        raise ScenarioError(f"--sweep {text!r}: a round trip cannot be negative")
    return key, vals


def svg(key: str, values: list[float], controllers: list[str], cells: dict[tuple[str, float], dict],
        *, title: str) -> str:
    """A grid: a row per controller, a column per value; green stable and passive, amber
    stable but not passive, red unstable; the lowest of min W_true and min E_cont written in each cell."""
    cw, ch, left, top = 74, 34, 110, 58
    w, h = left + cw * len(values) + 20, top + ch * len(controllers) + 70
    colour = {"ok": "#4caf50", "active": "#ffb300", "unstable": "#e53935"}
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" '
             f'font-size="11">', f'<rect width="{w}" height="{h}" fill="white"/>',
             f'<text x="{left}" y="18" font-size="13">{_esc(title)}</text>',
             f'<text x="{left}" y="{top - 22}">{_esc(key)}</text>']
    for i, v in enumerate(values):
        parts.append(f'<text x="{left + cw * i + cw / 2}" y="{top - 6}" text-anchor="middle">{v:g}</text>')
    for r, c in enumerate(controllers):
        y = top + ch * r
        parts.append(f'<text x="{left - 8}" y="{y + ch / 2 + 4}" text-anchor="end">{_esc(c)}</text>')
        for i, v in enumerate(values):
            s = cells[(c, v)]
            state = "unstable" if not s["stable"] else "ok" if s["passive"] else "active"
            lowest = min(s["min_W_true_J"], s["min_E_cont_J"])       # a NaN: diverged
            label = f"{lowest:+.3f}" if math.isfinite(lowest) and abs(lowest) < 1e3 else "diverged"
            x = left + cw * i
            parts.append(f'<rect x="{x + 1}" y="{y + 1}" width="{cw - 2}" height="{ch - 2}" '
                         f'fill="{colour[state]}"><title>{_esc(c)}, {_esc(key)} = {v:g}: {state}, '
                         f'min W_true {s["min_W_true_J"]:+.4f} J, min E_cont {s["min_E_cont_J"]:+.4f} J'
                         f'</title></rect>')
            parts.append(f'<text x="{x + cw / 2}" y="{y + ch / 2 + 4}" text-anchor="middle">{label}</text>')
    y = top + ch * len(controllers) + 22
    for i, (state, text) in enumerate((("ok", "stable and passive"), ("active", "stable, not passive"),
                                       ("unstable", "unstable"))):
        x = left + 150 * i
        parts.append(f'<rect x="{x}" y="{y - 10}" width="12" height="12" fill="{colour[state]}"/>')
        parts.append(f'<text x="{x + 17}" y="{y}">{text}</text>')
    parts.append(f'<text x="{left}" y="{y + 22}">cell text: the lower of min W_true and min E_cont [J]</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def _esc(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def run_sweep(base: Scenario, sweep: tuple[str, list[float]], prof: str, controllers: list[str], *,
              out: Path, picture: Path, save: bool, tag: str = "") -> tuple[dict[str, Any], str]:
    """The offline matrix over one key on one profile: the SVG ``picture`` and (its JSON, its Markdown section).

    ``tag`` tells the recordings of one profile's sweep from another's (``--save-sweep``).
    """
    key, values = sweep
    cells: dict[tuple[str, float], dict] = {}
    for c in controllers:
        for v in values:
            m = _sweep_cell(base.with_overrides({"controller.name": c}), key, v, prof,
                            out / f"sweep{tag}-{c}-{v:g}.rrd" if save else None)
            cells[(c, v)] = {k: m[k] for k in ("stable", "passive", "min_W_true_J", "min_E_cont_J",
                                               "passive_bound_J", "final_E_cont_J", "rms_track_mps",
                                               "rms_force_transparency_N", "chatter_mps")}
    where = "constant delays" if key == ROUND_TRIP else f"profile {Path(prof).stem}"
    title = f"where each controller stays stable and passive ({where}, {base.timing.duration_s:g} s)"
    picture.write_text(svg(key, values, controllers, cells, title=title), encoding="utf-8")
    doc = {"key": key, "values": values, "profile": None if key == ROUND_TRIP else prof,
           "cells": [{"controller": c, "value": v, **cells[(c, v)]} for c in controllers for v in values]}
    text = (f"\n### sweep of {key} ({where})\n\n![sweep]({picture.name})\n\n"
            "each cell: the verdict, then min E_cont / min W_true / the bound, in mJ\n\n"
            "| controller | " + " | ".join(f"{v:g}" for v in values) + " |\n"
            "|---|" + "---|" * len(values) + "\n")
    for c in controllers:
        text += f"| {c} | " + " | ".join(_sweep_text(cells[(c, v)]) for v in values) + " |\n"
    return doc, text


def _sweep_text(cell: dict[str, Any]) -> str:
    """One sweep cell in the Markdown table: its verdict and its two energies beside the bound [mJ]."""
    verdict = ("ok" if cell["passive"] else "not passive") if cell["stable"] else "**unstable**"
    energies = " / ".join(f"{cell[k] * 1e3:+.3f}" for k in ("min_E_cont_J", "min_W_true_J", "passive_bound_J"))
    return f"{verdict} {energies}"


def _row(scenario: str, profile: str, controller: str, summary: dict[str, Any], save: Path) -> dict[str, Any]:
    if "drift_m" in summary and summary["drift_m"] is not None:
        summary = {**summary, "drift_mm": summary["drift_m"] * 1e3}
    keep = {k: summary.get(k) for _, k, _ in COLUMNS}
    return {"scenario": scenario, "profile": profile, "controller": controller, "recording": str(save),
            "summary": summary, **keep}


def run(args: argparse.Namespace, scenarios: list[tuple[str, Scenario]]) -> int:
    """Every scenario × profile × controller; ``scenarios`` as (name or file, validated scenario)."""
    controllers = args.controller
    names = args.profile or ["paper"]
    for _, sc in scenarios:
        for name in names:                     # a bad profile stops the comparison before it starts
            check_history(sc, profiles.max_round_trip_ticks(profiles.load(name), sc.dt_ns))
    sweep = parse_sweep(args.sweep) if args.sweep else None
    if sweep and args.realtime:
        raise ScenarioError("compare --sweep runs offline only (each real-time cell takes its duration)")
    if sweep and len(scenarios) > 1:
        raise ScenarioError("compare --sweep sweeps one scenario: give one --scenario")
    base = scenarios[0][1]
    out = output_folder(args.out or Path("compare") / time.strftime("%Y%m%d-%H%M%S"), "--out")
    report = output_file(args.report or out / "comparison.md", "--report")
    mode = "real time (three processes over Zenoh, the relay applying the profile)" if args.realtime \
        else "offline (the simulator, the relay's sampler)"
    stop = threading.Event()
    signals.install_stop_handlers(stop)
    rows: list[dict[str, Any]] = []
    runs = [(n, sc, p, c) for n, sc in scenarios for p in names for c in controllers]
    # a real-time cell's demo is given its own scenario (and the same --set and flags)
    plans = {n: soak.plan(argparse.Namespace(**{**vars(args), "scenario": n if args.scenario else None}),
                          sc, len(runs)) for n, sc in scenarios}
    for i, (scen, sc, prof, ctrl) in enumerate(runs, 1):
        if stop.is_set():
            break
        stem, scen_stem = Path(prof).stem, Path(scen).stem
        save = out / (f"{scen_stem}-{stem}-{ctrl}.rrd" if len(scenarios) > 1 else f"{stem}-{ctrl}.rrd")
        label = f"[{i}/{len(runs)}]"
        if args.realtime:
            summary = soak.run_one(prof, ctrl, plans[scen], save, stop, label)
        else:
            summary = cell_offline(sc.with_overrides({"controller.name": ctrl}), prof, save, scenario_name=scen)
        rows.append(_row(scen_stem, stem, ctrl, summary, save))
        log.info(f"{label} {scen_stem} {stem} {ctrl}: " + ("error: " + summary["error"] if "error" in summary else
              f"stable {summary['stable']}, passive {summary['passive']}, "
              f"min W_true {summary['min_W_true_J']:+.4f} J, min E_cont {summary['min_E_cont_J']:+.4f} J"))
    text = markdown(rows, mode=mode, duration_s=base.timing.duration_s, dt_s=base.timing.dt_s)
    doc: dict[str, Any] = {"mode": "realtime" if args.realtime else "offline", "duration_s": base.timing.duration_s,
                           "dt_s": base.timing.dt_s, "stopped": stop.is_set(), "runs": rows}
    if sweep and not stop.is_set():
        swept = names[:1] if sweep[0] == ROUND_TRIP else names     # a round trip replaces the profile
        doc["sweeps"] = []
        for prof in swept:
            tag = "" if len(swept) == 1 else f"-{Path(prof).stem}"
            one, section = run_sweep(base, sweep, prof, controllers, out=out, save=args.save_sweep,
                                     picture=report.with_name(f"{report.stem}{tag}.svg"), tag=tag)
            doc["sweeps"].append(one)
            text += section
    report.write_text(text, encoding="utf-8")
    report.with_suffix(".json").write_text(runfiles.dumps(doc), encoding="utf-8")
    print(text, end="")
    log.info(f"report: {report} and {report.with_suffix('.json')}; recordings in {out}")
    complete = len(rows) == len(runs) and not stop.is_set()
    ok = complete and all("error" not in r["summary"] for r in rows)
    return exit_status.OK if ok else exit_status.FAILED
