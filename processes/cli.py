"""The ``tdpc-net`` command: simulate, paper, bench.

Results go to stdout (with ``--json`` exactly one JSON object); progress,
warnings and errors go to stderr.  Bad input exits with status 2 and a message
that names the file, key and value.
"""

from __future__ import annotations

import argparse
import math
import secrets
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from processes import common
from tdpc_net import metrics, paper, profiles
from tdpc_net.profiles import Profile, ProfileError
from tdpc_net.scenario import CONTROLLERS, Scenario, ScenarioError, load, parse_override
from tdpc_net.simulator import simulate


def run_timed(scenario: Scenario, profile: Profile | None = None, *,
              save: Path | None = None) -> dict[str, Any]:
    """Simulate and summarise; ``wall_s`` is the simulation's own wall time.

    With ``save``, the run is also written as a Rerun recording (the layout of
    a real-time run's, :mod:`tdpc_net.recording`).
    """
    t0 = time.perf_counter()
    result = simulate(scenario, profile=profile)
    wall = time.perf_counter() - t0
    out = metrics.compute(result)
    out["wall_s"] = wall
    out["real_time_factor"] = out["duration_s"] / wall if wall > 0 else math.inf
    if save is not None:
        from tdpc_net import recording
        save.parent.mkdir(parents=True, exist_ok=True)
        rec_id = f"sim-{save.stem}-{secrets.token_hex(3)}"
        recording.save_result(result, save, recording_id=rec_id, summary=out)
        out["recording"] = str(save)
        out["recording_id"] = rec_id
    return out


def _scenario_from_args(args: argparse.Namespace) -> Scenario:
    base = load(args.scenario) if args.scenario else Scenario()
    overrides = dict(parse_override(s) for s in args.set)
    for key, attr in (("controller.name", "controller"), ("delay.tf_s", "tf"),
                      ("delay.tb_s", "tb"), ("timing.dt_s", "dt"),
                      ("timing.duration_s", "duration")):
        value = getattr(args, attr, None)
        if value is not None:
            overrides[key] = value
    return base.with_overrides(overrides)


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", metavar="FILE", type=Path,
                   help="scenario TOML file (default: the paper scenario)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="override one scenario key, e.g. --set slave.Kp=40 (repeatable)")


def with_profile(scenario: Scenario, name: str | None) -> tuple[Scenario, Profile | None]:
    """Load a profile and record its initial base delays as the scenario's Tf, Tb."""
    if name is None:
        return scenario, None
    prof = profiles.load(name)
    return scenario.with_overrides({
        "delay.tf_s": prof.forward.base_delay_ms(0.0) / 1e3,
        "delay.tb_s": prof.backward.base_delay_ms(0.0) / 1e3}), prof


def cmd_simulate(args: argparse.Namespace) -> int:
    scenario, prof = with_profile(_scenario_from_args(args), args.profile)
    channel = (f"profile {prof.name}" if prof else
               f"Tf/Tb = {scenario.delay.tf_s:g}/{scenario.delay.tb_s:g} s")
    print(f"simulating {scenario.controller.name}, {channel}, ΔT = {scenario.timing.dt_s * 1e3:g} ms, "
          f"{scenario.n_ticks} ticks", file=sys.stderr)
    m = run_timed(scenario, prof, save=args.save)
    if args.json:
        print(common.dumps(m))
        return 0
    print_metrics(m)
    print(f"wall            {m['wall_s']:.3f} s ({m['real_time_factor']:.0f}× real time)")
    return 0


def print_metrics(m: dict[str, Any]) -> None:
    """The human-readable summary of an offline run's metrics."""
    cc = m["case_counts"]
    print(f"controller      {m['controller']}   (k = {m['round_trip_ticks']} ticks, "
          f"playout D = {m['playout_ticks']})")
    print(f"stable          {'yes' if m['stable'] else 'NO'}  (peak |v_m| {m['peak_v_m_mps']:.3f}, "
          f"|v_s| {m['peak_v_s_mps']:.3f}, bound {m['stable_v_bound_mps']:.3f} m/s)")
    print(f"observer W⁺     min {m['min_W_J']:.5f} J, final {m['final_W_J']:.5f} J")
    print(f"true W          min {m['min_W_true_J']:.5f} J, final {m['final_W_true_J']:.5f} J")
    print(f"continuous E    final {m['final_E_cont_J']:.5f} J "
          f"(master port {m['final_E_m_cont_J']:.4f}, slave port {m['final_E_s_cont_J']:.4f})")
    print(f"tracking        rms {m['rms_track_mps']:.4f} m/s "
          f"({m['rms_track_settled_mps']:.4f} after start-up)")
    if m["rms_f_pred_N"] == m["rms_f_pred_N"]:           # NaN: the controller predicts nothing
        print(f"prediction      rms {m['rms_f_pred_N']:.4f} N ({m['rms_f_pred_settled_N']:.4f} after start-up)")
    print(f"transparency    rms f_m − f_s {m['rms_force_transparency_N']:.4f} N "
          f"({m['rms_force_transparency_settled_N']:.4f} after start-up)")
    print(f"corrections     peak f_PC {m['peak_f_pc_N']:.3f} N, peak v_PC {m['peak_v_pc_mps']:.3f} m/s, "
          f"{m['pc_activations']} ticks")
    print("Table I         " + ", ".join(f"case {c}: {cc[c]}" for c in "123456")
          + f"; clipped α: {cc['clipped_negative_alpha']}; W<0 no row: {cc['unmatched_negative_W']};"
          f" guarded: {cc['guarded']}")


def cmd_paper(args: argparse.Namespace) -> int:
    base = load(args.scenario) if args.scenario else Scenario()
    base = base.with_overrides(dict(parse_override(s) for s in args.set))
    rows = []
    exps = paper.experiments()
    for i, exp in enumerate(exps, 1):
        print(f"[{i}/{len(exps)}] {exp.label} {exp.controller} Tf/Tb {exp.tf_s:g}/{exp.tb_s:g} s "
              f"ΔT {exp.dt_s * 1e3:g} ms", file=sys.stderr)
        save = None if args.save_dir is None else args.save_dir / f"{exp.slug}.rrd"
        rows.append((exp, run_timed(exp.scenario(base), save=save)))
    if args.json:
        print(common.dumps([{"label": e.label, **m} for e, m in rows]))
    else:
        print(paper.table(rows, markdown=args.markdown))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from tdpc_net import recording, report
    m = report.summarize(recording.read(args.recording), source=str(args.recording))
    if args.json:
        print(common.dumps(m))
    elif m.get("realtime") or "error" in m:
        from processes.demo import print_summary
        print_summary(m)
    else:
        print_metrics(m)
    return 0


#: what ``tdpc-net compare`` runs by default: the paper's baseline and scheme, and the field's others
CONTROLLERS_COMPARED = ("none", "tdpa", "ptdpc-deriv", "tdpn", "wave")


def cmd_compare(args: argparse.Namespace) -> int:
    from processes import compare
    if args.duration <= 0:
        raise ScenarioError(f"compare: --duration {args.duration:g}: must be > 0")
    base = _scenario_from_args(args)
    return compare.run(args, base)


def cmd_soak(args: argparse.Namespace) -> int:
    from processes import soak
    if args.duration <= 0:
        raise ScenarioError(f"soak: --duration {args.duration:g}: must be > 0")
    return soak.run(args)


def cmd_profiles(args: argparse.Namespace) -> int:
    if args.action == "check":
        if not args.file:
            raise ProfileError("profiles check: give a profile FILE (or a shipped name)")
        prof = profiles.load(args.file)
        print(f"{prof.path}: ok")
        print(profiles.summary_line(prof))
        return 0
    for name in profiles.shipped():
        print(profiles.summary_line(profiles.load(name)))
    return 0


def cmd_endpoint(args: argparse.Namespace) -> int:
    from processes import endpoint
    if not args.session:
        raise ScenarioError(f"{args.command}: --session is required (the launcher's session name)")
    return endpoint.run(args.command, _scenario_from_args(args), args)


def cmd_relay(args: argparse.Namespace) -> int:
    from processes import relay
    if not args.session:
        raise ScenarioError("relay: --session is required (the launcher's session name)")
    return relay.run(args)


def cmd_demo(args: argparse.Namespace) -> int:
    from processes import demo
    scenario = _scenario_from_args(args)
    if args.zenoh_config is not None and not args.zenoh_config.exists():
        raise FileNotFoundError(f"--zenoh-config {args.zenoh_config}: no such file")
    if args.protocol == "tls" and args.zenoh_config is None:
        raise ScenarioError("demo --protocol tls: give --zenoh-config FILE with the TLS certificates (README, TLS)")
    profiles.load(args.profile)          # validate before anything starts
    return demo.run(args, scenario)


def cmd_start(args: argparse.Namespace) -> int:
    from processes import conductor
    if not args.session:
        raise ScenarioError("start: --session is required (the processes' session name)")
    return conductor.run(args, _scenario_from_args(args))


def cmd_bench(args: argparse.Namespace) -> int:
    from processes import bench
    if args.repeats < 1:
        raise ScenarioError(f"bench: --repeats {args.repeats}: need at least 1 run")
    if args.duration < 1.0:
        raise ScenarioError(f"bench: --duration {args.duration:g}: need at least 1 s (the round trip is 0.5 s)")
    if args.realtime:
        print(common.dumps(bench.run_realtime(duration_1ms_s=args.duration_1ms, duration_10ms_s=args.duration_10ms)))
        return 0
    print(common.dumps(bench.run(repeats=args.repeats, duration_s=args.duration)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tdpc-net", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("simulate", help="offline run of one scenario through constant delays")
    p.add_argument("--controller", choices=CONTROLLERS, help="passivity controller (default ptdpc-deriv)")
    p.add_argument("--tf", type=float, metavar="S", help="forward delay master→slave [s]")
    p.add_argument("--tb", type=float, metavar="S", help="backward delay slave→master [s]")
    p.add_argument("--dt", type=float, metavar="S", help="sample time ΔT [s]")
    p.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    p.add_argument("--profile", metavar="NAME|FILE",
                   help="netem-style delay profile instead of constant --tf/--tb (see `tdpc-net profiles`)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.add_argument("--save", metavar="FILE.rrd", type=Path, help="also write the run as a Rerun recording")
    _add_scenario_args(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("profiles", help="list the shipped delay profiles, or check one")
    p.add_argument("action", nargs="?", choices=["list", "check"], default="list")
    p.add_argument("file", nargs="?", help="profile file (or shipped name) to check")
    p.set_defaults(func=cmd_profiles)

    p = sub.add_parser("paper", help="run the paper's experiments (Figs. 3–6) and print one table")
    p.add_argument("--markdown", action="store_true", help="Markdown table")
    p.add_argument("--json", action="store_true", help="one JSON array of the runs' metrics")
    p.add_argument("--save-dir", metavar="DIR", type=Path, help="write every run as DIR/<run>.rrd")
    _add_scenario_args(p)
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser("report", help="read a run's .rrd back and print its metrics")
    p.add_argument("recording", type=Path, metavar="RUN.rrd")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=cmd_report)

    for role in ("master", "slave"):
        p = sub.add_parser(role, help=f"run the {role} process (normally started by `tdpc-net demo`)")
        p.add_argument("--controller", choices=CONTROLLERS)
        p.add_argument("--dt", type=float, metavar="S", help="sample time ΔT [s]")
        p.add_argument("--out", default=".", metavar="DIR", help="where to write the run's records")
        p.add_argument("--start-timeout", type=float, default=30.0, metavar="S",
                       help="give up when no start message comes within S seconds")
        p.add_argument("--drain-s", type=float, default=0.2, metavar="S",
                       help="after the last tick, keep counting arrivals for S seconds")
        _add_scenario_args(p)
        common.add_zenoh_args(p)
        common.add_recording_args(p)
        p.set_defaults(func=cmd_endpoint)

    p = sub.add_parser("relay", help="run the delay relay (normally started by `tdpc-net demo`)")
    p.add_argument("--profile", default="paper", metavar="NAME|FILE")
    p.add_argument("--out", default=".", metavar="DIR")
    p.add_argument("--start-timeout", type=float, default=30.0, metavar="S")
    p.add_argument("--drain-s", type=float, default=0.3, metavar="S",
                   help="after the end, keep counting the senders' last messages for S seconds")
    common.add_zenoh_args(p)
    common.add_recording_args(p)
    p.set_defaults(func=cmd_relay)

    p = sub.add_parser("demo", help="master, slave and relay as three processes over Zenoh, one run")
    p.add_argument("--profile", default="paper", metavar="NAME|FILE", help="delay profile (default paper)")
    p.add_argument("--controller", choices=CONTROLLERS, help="passivity controller (default ptdpc-deriv)")
    p.add_argument("--dt", type=float, metavar="S", help="sample time ΔT [s] (default 0.01)")
    p.add_argument("--duration", type=float, default=20.0, metavar="S", help="run length [s]")
    p.add_argument("--session", help="session name (default: unique per launch)")
    p.add_argument("--out", metavar="DIR", help="keep the processes' own recordings and reports in DIR")
    p.add_argument("--save", metavar="FILE.rrd",
                   help="the run's merged Rerun recording (default recordings/<session>-<time>.rrd)")
    live = p.add_mutually_exclusive_group()
    live.add_argument("--viewer", action="store_true", help="show the run live in the native Rerun viewer")
    live.add_argument("--web", action="store_true",
                      help="serve the web viewer on 127.0.0.1 and print its URL (serves until Ctrl-C)")
    p.add_argument("--start-timeout", type=float, default=20.0, metavar="S",
                   help="how long the processes may take to come up")
    p.add_argument("--protocol", choices=["tcp", "tls"], default="tcp",
                   help="Zenoh transport between the processes (tls needs --zenoh-config with the certificates)")
    p.add_argument("--zenoh-config", metavar="FILE.json5", type=Path,
                   help="Zenoh configuration for every process of the run (TLS certificates, …)")
    p.add_argument("--status", metavar="FILE.json",
                   help="keep FILE.json up to date with the run's progress (time, lowest W_true so far)")
    p.add_argument("--no-restart", action="store_true",
                   help="end the run when the slave or the relay dies, instead of restarting it into the run")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    _add_scenario_args(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("start", help="start a run of master, slave and relay started elsewhere (other hosts)")
    p.add_argument("--profile", default="paper", metavar="NAME|FILE",
                   help="the relay's delay profile (the slave's playout delay comes from it)")
    p.add_argument("--dt", type=float, metavar="S", help="sample time ΔT [s] (as given to master and slave)")
    p.add_argument("--duration", type=float, default=20.0, metavar="S", help="run length [s]")
    p.add_argument("--start-timeout", type=float, default=60.0, metavar="S",
                   help="how long to wait for the three processes")
    _add_scenario_args(p)
    common.add_zenoh_args(p)
    p.set_defaults(func=cmd_start)

    p = sub.add_parser("soak", help="every profile × controller as a real-time demo, judged; a report")
    p.add_argument("--profiles", nargs="+", metavar="NAME|FILE", help="delay profiles (default: every shipped one)")
    p.add_argument("--controller", nargs="+", choices=CONTROLLERS, help="controllers (default ptdpc-deriv)")
    p.add_argument("--duration", type=float, default=60.0, metavar="S", help="length of each run [s]")
    p.add_argument("--dt", type=float, metavar="S", help="sample time ΔT [s] (default 0.01)")
    p.add_argument("--out", metavar="DIR", help="recordings and logs (default soak/<time>/)")
    p.add_argument("--report", metavar="PATH.md", help="the Markdown report (and PATH.json); default <out>/report.md")
    p.set_defaults(func=cmd_soak)

    p = sub.add_parser("compare", help="controllers side by side on the same profiles; a Markdown table, "
                                       "a recording per cell, optionally a parameter sweep")
    p.add_argument("--controllers", nargs="+", choices=CONTROLLERS,
                   help="controllers (default: " + " ".join(CONTROLLERS_COMPARED) + ")")
    p.add_argument("--profiles", nargs="+", metavar="NAME|FILE", help="delay profiles (default: paper)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--offline", action="store_true", help="through the simulator (the default)")
    mode.add_argument("--realtime", action="store_true", help="as real-time demos (three processes each)")
    p.add_argument("--duration", type=float, default=20.0, metavar="S", help="length of each run [s]")
    p.add_argument("--dt", type=float, metavar="S", help="sample time ΔT [s] (default 0.01)")
    p.add_argument("--sweep", metavar="KEY=V1,V2,…",
                   help="offline: repeat over one scenario key (or round_trip_s) and draw <report>.svg")
    p.add_argument("--save-sweep", action="store_true", help="also record every sweep cell")
    p.add_argument("--out", metavar="DIR", help="recordings (default compare/<time>/)")
    p.add_argument("--report", metavar="PATH.md", help="the Markdown table (and PATH.json, PATH.svg); "
                   "default <out>/comparison.md")
    _add_scenario_args(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("bench", help="timing figures as one JSON object")
    p.add_argument("--repeats", type=int, default=5, help="simulator runs per ΔT (median reported)")
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    p.add_argument("--realtime", action="store_true",
                   help="instead: relay accuracy and pacing of real demos at 1 ms and 10 ms")
    p.add_argument("--duration-1ms", type=float, default=20.0, metavar="S", help="1 kHz demo length")
    p.add_argument("--duration-10ms", type=float, default=60.0, metavar="S", help="100 Hz demo length")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, ProfileError, FileNotFoundError, ValueError) as exc:
        print(f"tdpc-net: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
