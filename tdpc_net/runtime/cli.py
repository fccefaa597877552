"""The ``tdpc-net`` command: one subcommand for each thing a user runs.

Results go to stdout (with ``--json`` exactly one JSON object); progress,
warnings and errors go to stderr through :mod:`logging` (``-v``/``-q``).  The
exit statuses are those of :mod:`tdpc_net.runtime.exit_status` (README, "Exit
status"): bad input exits 2 before anything runs, with a message that names
the file, key or flag and the value.  This module is the top of the runtime:
it imports the commands' modules, none of them imports it.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import textwrap
from pathlib import Path
from typing import Any, Sequence

import tdpc_net
from tdpc_net import profiles
from tdpc_net.controllers.catalog import DEFAULT as DEFAULT_CONTROLLER
from tdpc_net.maps.picture import LAYERS
from tdpc_net.profiles import ProfileError
from tdpc_net.scenario import CONTROLLERS, Scenario, ScenarioError, load, parse_override

from . import exit_status, runfiles, transport, verbosity
from .outputs import output_file, output_folder

# The commands import what they run when they run it: a bad flag or path is
# reported before scipy, Rerun and Zenoh are loaded (exit 2 in well under a second).

log = logging.getLogger("tdpc_net.cli")

#: what ``tdpc-net compare`` runs by default: the default controller, the paper's baseline and
#: scheme, and the field's others
CONTROLLERS_COMPARED = ("ptdpc-anchored", "none", "tdpa", "ptdpc-deriv", "tdpn", "wave")

#: flags that mirror a scenario key: (attribute, key); None means "the scenario's value"
SCENARIO_FLAGS = (("controller", "controller.name"), ("tf", "delay.tf_s"), ("tb", "delay.tb_s"),
                  ("dt", "timing.dt_s"), ("duration", "timing.duration_s"), ("rt", "timing.realtime_scheduling"))


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """``--scenario`` (or the paper scenario), then ``--set``, then the flags that mirror a key.

    Where ``--scenario`` takes several (``compare``), the first; :func:`scenarios_from_args` gives all.
    """
    return scenarios_from_args(args)[0][1]


def scenarios_from_args(args: argparse.Namespace) -> list[tuple[str, Scenario]]:
    """Every ``--scenario`` given (name or file, and the scenario), each with ``--set`` and the flags."""
    given = getattr(args, "scenario", None)
    names = given if isinstance(given, list) else [given]
    return [(name or "paper", _one_scenario(args, name)) for name in names]


def _one_scenario(args: argparse.Namespace, name: str | None) -> Scenario:
    base = load(name) if name else Scenario()
    overrides = dict(parse_override(s) for s in getattr(args, "set", []))
    for attr, key in SCENARIO_FLAGS:
        value = getattr(args, attr, None)
        if value is not None and not isinstance(value, list):
            overrides[key] = value
    scenario = base.with_overrides(overrides)
    scenario.excitation                   # a trajectory's file is read (and judged) before anything runs
    return scenario


# -- the commands ------------------------------------------------------------------------

def cmd_simulate(args: argparse.Namespace, scenario: Scenario) -> int:     # has scenario flags
    from .offline import print_metrics, run_timed, with_profile
    scenario, prof = with_profile(scenario, args.profile)
    channel = (f"profile {prof.name}" if prof else
               f"Tf/Tb = {scenario.delay.tf_s:g}/{scenario.delay.tb_s:g} s")
    log.info(f"simulating {scenario.controller.name}, {channel}, ΔT = {scenario.timing.dt_s * 1e3:g} ms, "
             f"{scenario.n_ticks} ticks")
    m = run_timed(scenario, prof, save=args.save, scenario_name=args.scenario or "paper")
    if args.json:
        print(runfiles.dumps(m))
        return exit_status.OK
    print_metrics(m)
    print(f"wall            {m['wall_s']:.3f} s ({m['real_time_factor']:.0f}× real time)")
    return exit_status.OK


def cmd_paper(args: argparse.Namespace, scenario: Scenario) -> int:     # has scenario flags
    from tdpc_net.analysis import paper
    from .offline import available_cores, run_timed_many
    jobs = available_cores() if args.jobs is None else args.jobs
    if jobs < 1:
        raise ScenarioError(f"paper: --jobs {jobs}: need at least 1 process")
    exps = paper.experiments()

    def finished(i: int) -> None:
        e = exps[i]
        log.info(f"[{i + 1}/{len(exps)}] {e.label} {e.controller} Tf/Tb {e.tf_s:g}/{e.tb_s:g} s "
                 f"ΔT {e.dt_s * 1e3:g} ms")
    runs = [(e.scenario(scenario), None if args.save_dir is None else args.save_dir / f"{e.slug}.rrd") for e in exps]
    rows = list(zip(exps, run_timed_many(runs, jobs=jobs, finished=finished)))
    if args.json:
        print(runfiles.dumps([{"label": e.label, **m} for e, m in rows]))
    else:
        print(paper.table(rows, markdown=args.markdown))
    return exit_status.OK


def cmd_report(args: argparse.Namespace, scenario: Scenario | None) -> int:
    from tdpc_net.analysis import report
    from .offline import print_metrics
    if (args.recording is None) == (args.spools is None):
        raise ScenarioError("report: give a recording RUN.rrd, or --spools DIR (not both)")
    if args.spools is not None:
        from .rebuild import rebuild
        if not args.spools.is_dir():
            raise FileNotFoundError(f"--spools {args.spools}: no such folder")
        m = rebuild(args.spools, args.save or output_file(args.spools / "run.rrd", "--save"))
    else:
        if args.save is not None:
            raise ScenarioError("report: --save goes with --spools (a recording is read, not written)")
        m = report.summarize_file(args.recording)
    if args.json:
        print(runfiles.dumps(m))
    elif m.get("realtime") or "error" in m:
        from .demo import print_summary
        print_summary(m)
    else:
        print_metrics(m)
    return exit_status.OK


def cmd_merge(args: argparse.Namespace, scenario: Scenario | None) -> int:
    from .demo import print_summary
    from .merge import merge
    m = merge(args.recordings, args.save)
    if args.json:
        print(runfiles.dumps(m))
    else:
        print_summary(m)
    return exit_status.OK


def cmd_profiles(args: argparse.Namespace, scenario: Scenario | None) -> int:
    if args.action == "check":
        if not args.file:
            raise ProfileError("profiles check: give a profile FILE (or a shipped name)")
        prof = profiles.load(args.file)
        print(f"{prof.path}: ok")
        print(profiles.summary_line(prof))
        return exit_status.OK
    if args.file:
        raise ProfileError(f"profiles list: takes no file (got {args.file!r}); did you mean `profiles check`?")
    for name in profiles.shipped():
        print(profiles.summary_line(profiles.load(name)))
    return exit_status.OK


def cmd_controllers(args: argparse.Namespace, scenario: Scenario | None) -> int:
    from tdpc_net.controllers import catalog
    for name in catalog.NAMES:
        print(f"{name:<16} {catalog.info(name).summary}")
    for name, plug in catalog.plugged().items():
        print(f"{name:<16} {plug.info.summary}  [{plug.distribution}]")
    return exit_status.OK


def cmd_scenarios(args: argparse.Namespace, scenario: Scenario | None) -> int:
    from tdpc_net import scenario as scenarios
    for name in scenarios.shipped():
        print(f"{name:<16} {scenarios.description(name)}")
    return exit_status.OK


def cmd_endpoint(args: argparse.Namespace, scenario: Scenario) -> int:     # has scenario flags
    from . import endpoint
    return endpoint.run(args.command, scenario, args)


def cmd_device(args: argparse.Namespace, scenario: Scenario) -> int:     # has scenario flags
    from . import emulated_device
    return emulated_device.run(scenario, args)


def cmd_robot(args: argparse.Namespace, scenario: Scenario) -> int:     # has scenario flags
    from . import emulated_robot
    return emulated_robot.run(scenario, args)


def cmd_operator(args: argparse.Namespace, scenario: Scenario | None) -> int:
    from . import operator_page
    return operator_page.run(args)


def cmd_relay(args: argparse.Namespace, scenario: Scenario | None) -> int:
    from . import relay
    return relay.run(args)


def cmd_demo(args: argparse.Namespace, scenario: Scenario) -> int:     # has scenario flags
    from . import demo
    if args.zenoh_config is not None and not args.zenoh_config.is_file():
        raise FileNotFoundError(f"--zenoh-config {args.zenoh_config}: no such file")
    if args.certs is not None:
        if args.zenoh_config is not None:
            raise ScenarioError("demo --certs DIR gives each process its own Zenoh configuration: "
                                "leave out --zenoh-config")
        from .certs import role_configs
        role_configs(args.certs)
    elif args.protocol == "tls" and args.zenoh_config is None:
        raise ScenarioError("demo --protocol tls: give --zenoh-config FILE with the TLS certificates, "
                            "or --certs DIR (README, TLS)")
    profiles.load(args.profile)          # validate before anything starts
    if args.operator == "web" and scenario.operator.excitation != "live":   # the page's command drives the hand
        scenario = scenario.with_overrides({"operator.excitation": "live"})
        args.set = [*args.set, "operator.excitation=live"]
    args.rt = scenario.timing.realtime_scheduling       # the relay, which reads no scenario, is told
    status = demo.run(args, scenario)
    from tdpc_net.io import rerun_writer
    if rerun_writer.left_behind():       # a stalled viewer's stream: Rerun would wait for it at exit
        sys.stdout.flush()
        logging.shutdown()
        os._exit(status)                 # the run is over, its files closed, its summary out
    return status


def cmd_certs(args: argparse.Namespace, scenario: Scenario | None) -> int:
    from . import certs
    req = certs.CertRequest(folder=output_folder(args.folder, "certs"), hosts=certs.parse_hosts(args.host),
                            days=args.days, access=not args.no_access_control)
    configs = certs.make(req)
    for role, path in configs.items():
        print(f"{role}: {path}")
    return exit_status.OK


def cmd_start(args: argparse.Namespace, scenario: Scenario) -> int:     # has scenario flags
    from . import conductor
    return conductor.run(args, scenario)


def cmd_soak(args: argparse.Namespace, scenario: Scenario) -> int:     # has scenario flags
    from . import soak
    return soak.run(args, scenario)


def cmd_compare(args: argparse.Namespace, scenario: Scenario | None) -> int:
    from . import compare
    return compare.run(args, scenarios_from_args(args))


def cmd_map(args: argparse.Namespace, scenario: Scenario) -> int:     # has scenario flags
    from . import map_command
    return map_command.run(args, scenario)


def cmd_bench(args: argparse.Namespace, scenario: Scenario | None) -> int:
    from . import bench
    if args.repeats < 1:
        raise ScenarioError(f"bench: --repeats {args.repeats}: need at least 1 run")
    if args.duration < 1.0:
        raise ScenarioError(f"bench: --duration {args.duration:g}: need at least 1 s (the round trip is 0.5 s)")
    if args.dask:
        if args.dask_cells < 2:
            raise ScenarioError(f"bench: --dask-cells {args.dask_cells}: need at least 2 cells")
        print(runfiles.dumps(bench.run_dask(cells=args.dask_cells, duration_s=args.duration)))
        return exit_status.OK
    if args.map:
        if args.map_side < 2:
            raise ScenarioError(f"bench: --map-side {args.map_side}: need at least 2 values an axis")
        print(runfiles.dumps(bench.run_map(side=args.map_side, dt_s=args.map_dt, duration_s=args.duration)))
        return exit_status.OK
    if args.device:
        print(runfiles.dumps(bench.run_device(duration_s=args.duration)))
        return exit_status.OK
    if args.robot:
        print(runfiles.dumps(bench.run_robot(duration_s=args.duration)))
        return exit_status.OK
    if args.realtime:
        print(runfiles.dumps(bench.run_realtime(duration_1ms_s=args.duration_1ms, duration_10ms_s=args.duration_10ms)))
        return exit_status.OK
    print(runfiles.dumps(bench.run(repeats=args.repeats, duration_s=args.duration)))
    return exit_status.OK


# -- output paths, checked before anything runs --------------------------------------------

#: (attribute, flag, file or folder) of every output path a command may take
OUTPUTS = (("save", "--save", "file"), ("report", "--report", "file"), ("out", "--out", "folder"),
           ("save_dir", "--save-dir", "folder"), ("rrd", "--rrd", "file"), ("status", "--status", "file"))


def check_outputs(args: argparse.Namespace) -> None:
    """Create missing parent folders and probe every output path given; exit 2 on one that fails."""
    for attr, flag, kind in OUTPUTS:
        value = getattr(args, attr, None)
        if value is not None:
            setattr(args, attr, output_file(value, flag) if kind == "file" else output_folder(value, flag))


# -- the parser ----------------------------------------------------------------------------

class _Help(argparse.RawDescriptionHelpFormatter):
    """Descriptions as written; every option's default shown unless it has none to show."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if ("default" in text or d is None or d is False or d == [] or d == argparse.SUPPRESS
                or action.nargs == 0 or not action.option_strings):
            return text
        return text + " (default: %(default)s)"


SCENARIO_DEFAULT = "default: the scenario's {key}, {value} in the paper scenario"


def _mirror(p: argparse.ArgumentParser | argparse._ArgumentGroup, *flags: str, attr: str, key: str, help: str, **kw: Any) -> None:
    """A flag that mirrors a scenario key: None unless given, so the scenario decides."""
    section, name = key.split(".")
    value = getattr(getattr(Scenario(), section), name)
    p.add_argument(*flags, dest=attr, default=None, **kw,
                   help=f"{help} ({SCENARIO_DEFAULT.format(key=key, value=value)})")


def _add_scenario_args(p: argparse.ArgumentParser, *, dt: bool = True, duration: bool = True,
                       controller: str | None = "one", many: bool = False) -> None:
    g = p.add_argument_group("scenario (every flag here overrides one key of the scenario file)")
    if many:
        g.add_argument("--scenario", metavar="NAME|FILE", nargs="+",
                       help="scenarios, one table each: shipped names (`tdpc-net scenarios`) or scenario "
                            "TOML files (default: the paper scenario)")
    else:
        g.add_argument("--scenario", metavar="NAME|FILE",
                       help="a shipped scenario (`tdpc-net scenarios`) or a scenario TOML file "
                            "(default: the paper scenario, tdpc_net/scenarios/paper.toml)")
    g.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="override one scenario key, e.g. --set slave.Kp=40 (repeatable)")
    if controller == "one":
        _mirror(g, "--controller", attr="controller", key="controller.name", metavar="NAME",
                help="passivity controller: " + ", ".join(CONTROLLERS) + " or a plugged one (`tdpc-net controllers`)")
    if dt:
        _mirror(g, "--dt", attr="dt", key="timing.dt_s", type=float, metavar="S", help="sample time ΔT [s]")
        _mirror(g, "--rt", attr="rt", key="timing.realtime_scheduling", action="store_const", const=True,
                help="real-time runs: the paced threads under SCHED_FIFO, memory locked, where permitted")
    if duration:
        _mirror(g, "--duration", attr="duration", key="timing.duration_s", type=float, metavar="S",
                help="run length [s]")


def _add_controllers(p: argparse.ArgumentParser, default: Sequence[str]) -> None:
    p.add_argument("--controller", nargs="+", metavar="NAME", default=list(default),
                   help=f"passivity controllers, one run each: {', '.join(CONTROLLERS)} or plugged ones "
                        "(`tdpc-net controllers`) "
                        f"(default: {' '.join(default)})")


def _add_profile(p: argparse.ArgumentParser, *, default: str | None, help: str) -> None:
    p.add_argument("--profile", default=default, metavar="NAME|FILE",
                   help=f"{help}: a shipped name (`tdpc-net profiles`) or a profile file")


def _add_profiles(p: argparse.ArgumentParser, default_help: str) -> None:
    p.add_argument("--profile", nargs="+", metavar="NAME|FILE", dest="profile",
                   help=f"delay profiles, one run each: shipped names or files (default: {default_help})")


def _subcommand(sub: Any, name: str, summary: str, description: str, common_flags: argparse.ArgumentParser,
                func: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(name, help=summary, parents=[common_flags], formatter_class=_Help,
                       description=summary[0].upper() + summary[1:] + ".\n\n"
                       + textwrap.fill(" ".join(description.split()), 88))
    p.set_defaults(func=func)
    return p


def _add_process_args(p: argparse.ArgumentParser, *, drain_s: float, start_timeout_s: float) -> None:
    p.add_argument("--out", default=Path("."), type=Path, metavar="DIR",
                   help="where to write this process's records: <role>.json, .spool, .rrd")
    p.add_argument("--start-timeout", type=float, default=start_timeout_s, metavar="S",
                   help="give up (exit 3) when no start message comes within S seconds")
    p.add_argument("--drain-s", type=float, default=drain_s, metavar="S",
                   help="after the last tick, keep counting arrivals for S seconds")
    transport.add_zenoh_args(p, session_required=True)
    runfiles.add_recording_args(p)


def _add_side_process_args(p: argparse.ArgumentParser, role: str, *, start_timeout_s: float) -> None:
    """The flags of a process beside the master (a device, the operator page): its report, its start, Zenoh."""
    p.add_argument("--out", default=Path("."), type=Path, metavar="DIR",
                   help=f"where to write this process's report: {role}.json")
    p.add_argument("--start-timeout", type=float, default=start_timeout_s, metavar="S",
                   help="give up (exit 3) when no start message comes within S seconds")
    p.add_argument("--supervised", action="store_true",
                   help="end cleanly once the launcher that started this process is gone")
    transport.add_zenoh_args(p, session_required=True)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tdpc-net", formatter_class=_Help,
        description="tdpc-net: delayed bilateral teleoperation over Eclipse Zenoh, stabilised by "
                    "predictive Time Domain Passivity Control.  `tdpc-net COMMAND --help` describes "
                    "each command.")
    parser.add_argument("--version", action="version", version=f"tdpc-net {tdpc_net.__version__}")
    common_flags = argparse.ArgumentParser(add_help=False)
    verbosity.add_args(common_flags)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = _subcommand(sub, "demo", "master, slave and relay as three processes over Zenoh, one run", """
        Starts the relay, the master and the slave as three processes on this machine (Zenoh peers on
        127.0.0.1), waits for their liveliness, starts them on one tick grid, and prints one summary when
        the run ends (the metrics of `simulate --json`, plus every message accounted for, pacing, memory).
        The run is recorded into one Rerun file; Ctrl-C at any moment still leaves a valid recording.
        A killed slave or relay is restarted into the run.""", common_flags, cmd_demo)
    _add_profile(p, default="paper", help="the relay's delay profile")
    p.add_argument("--session", help="session name scoping every Zenoh key (default: unique per launch)")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="keep the processes' own records (spools, reports) in DIR (default: a temporary folder)")
    p.add_argument("--save", metavar="FILE.rrd", type=Path,
                   help="the run's Rerun recording (default: recordings/<session>-<time>.rrd)")
    live = p.add_mutually_exclusive_group()
    live.add_argument("--viewer", action="store_true", help="show the run live in the native Rerun viewer")
    live.add_argument("--web", action="store_true",
                      help="serve the web viewer on 127.0.0.1 and print its URL (serves until Ctrl-C)")
    live.add_argument("--connect-viewer", metavar="URL",
                      help="show the run live in a Rerun viewer already running at URL "
                           "(rerun+http://HOST:PORT/proxy); one that stops taking data is left behind "
                           "when the run ends, the file written regardless (docs/recording.md)")
    p.add_argument("--start-timeout", type=float, default=20.0, metavar="S",
                   help="how long the processes may take to come up")
    p.add_argument("--protocol", choices=["tcp", "tls"], default="tcp",
                   help="Zenoh transport between the processes (tls needs --zenoh-config with the certificates; --certs implies it)")
    p.add_argument("--zenoh-config", metavar="FILE.json5", type=Path,
                   help="Zenoh configuration for every process of the run (TLS certificates, …)")
    p.add_argument("--certs", metavar="DIR", type=Path,
                   help="mutual TLS with access control: each process with its role's configuration "
                        "from DIR (written by `tdpc-net certs DIR`)")
    p.add_argument("--status", metavar="FILE.json", type=Path,
                   help="keep FILE.json up to date with the run's progress (time, lowest W_true so far)")
    p.add_argument("--no-restart", action="store_true",
                   help="end the run when the slave or the relay dies, instead of restarting it into the run")
    p.add_argument("--operator", choices=["model", "web"], default="model",
                   help="web: a person drives the run from the operator page (`tdpc-net operator`, started as "
                        "a process of the run; operator.excitation = live), docs/devices.md")
    p.add_argument("--device", choices=["emulated", "none"], default="emulated",
                   help="with master.device = external: start the emulated device (`tdpc-net device`) as a "
                        "fourth process, or none — a device of your own joins the session (docs/devices.md)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    _add_scenario_args(p)

    p = _subcommand(sub, "simulate", "offline run of one scenario, both cores on a virtual clock", """
        Steps the master and slave cores in lockstep through constant delays (--tf/--tb) or through the
        relay's sampler of a delay profile (--profile), as fast as the machine goes, and prints the run's
        metrics (docs/metrics.md).  --save writes the run as a Rerun recording with the layout of a
        real-time run's.""", common_flags, cmd_simulate)
    _add_profile(p, default=None, help="delay profile instead of constant delays")
    _mirror(p, "--tf", attr="tf", key="delay.tf_s", type=float, metavar="S", help="forward delay master→slave [s]")
    _mirror(p, "--tb", attr="tb", key="delay.tb_s", type=float, metavar="S", help="backward delay slave→master [s]")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.add_argument("--save", metavar="FILE.rrd", type=Path, help="also write the run as a Rerun recording")
    _add_scenario_args(p)

    p = _subcommand(sub, "profiles", "list the shipped delay profiles, or check one", """
        `tdpc-net profiles` prints one line per shipped netem-style delay profile; `tdpc-net profiles
        check FILE` validates a profile file (or a shipped name) and prints its summary, or exits 2 with
        a message that names the file, the key and the bad value.""", common_flags, cmd_profiles)
    p.add_argument("action", nargs="?", choices=["list", "check"], default="list",
                   help="list (the default) or check")
    p.add_argument("file", nargs="?", help="the profile file (or shipped name) to check")

    _subcommand(sub, "scenarios", "list the shipped scenarios, a line each", """
        `tdpc-net scenarios` prints the name and the one-line description of every scenario that ships
        with the package (docs/scenarios.md); `--scenario NAME` runs one, and `--scenario FILE` a copy of
        one that you changed.""", common_flags, cmd_scenarios)

    _subcommand(sub, "controllers", "list the passivity controllers, built in and plugged, a line each", """
        `tdpc-net controllers` prints the name and the one-line description of every controller a scenario's
        controller.name may be: the built-in ones, then those other installed packages register under the
        tdpc_net.controllers entry-point group, with the package's name (docs/design.md §3.12).""",
                common_flags, cmd_controllers)

    p = _subcommand(sub, "paper", "the paper's experiments (Figs. 3–6) offline, one table", """
        Runs the paper's experiments — no delay, delay without controller, ptdpc, ptdpc-deriv, both delay
        orders, at 10 and 1 ms — through the simulator and prints one table (docs/paper-reproduction.md
        discusses it).""", common_flags, cmd_paper)
    p.add_argument("--markdown", action="store_true", help="a Markdown table")
    p.add_argument("--json", action="store_true", help="one JSON array of the runs' metrics")
    p.add_argument("--save-dir", metavar="DIR", type=Path, help="write every run as DIR/<run>.rrd")
    p.add_argument("--jobs", "-j", type=int, metavar="N",
                   help="runs side by side, each in its own process (default: this machine's cores; "
                        "the results are the same for any N)")
    _add_scenario_args(p, dt=False, duration=False, controller=None)

    p = _subcommand(sub, "report", "a saved run's metrics, recomputed from its .rrd", """
        Reads a recording written by demo, simulate --save, paper --save-dir or a process (or the merge
        of a run's per-process files), recomputes the metrics from the recorded streams and prints what
        the run printed.  With --spools DIR instead: rebuilds the recording of a demo whose launcher was
        killed from the spools in its run folder (its log's "run folder"), and prints its summary.""",
                    common_flags, cmd_report)
    p.add_argument("recording", type=Path, metavar="RUN.rrd", nargs="?", help="the recording")
    p.add_argument("--spools", type=Path, metavar="DIR",
                   help="rebuild the run from the spools in DIR (a killed launcher's run folder) instead")
    p.add_argument("--save", type=Path, metavar="FILE.rrd",
                   help="with --spools: where the rebuilt recording goes (default DIR/run.rrd)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")

    p = _subcommand(sub, "merge", "one run's per-process recordings (several hosts) as one, summarised", """
        Reads the recordings the processes of one run wrote on their hosts (<out>/<role>.rrd) together,
        their streams interleaved in time, into one recording laid out as a demo's (the streams that need
        both sides, the summary, the run's name) and prints the summary, as `report` would of it.""",
                    common_flags, cmd_merge)
    p.add_argument("recordings", type=Path, nargs="+", metavar="ROLE.rrd", help="the processes' recordings")
    p.add_argument("--save", type=Path, metavar="RUN.rrd", required=True, help="the merged recording")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")

    for role, what in (("master", "operator, master device and the passivity controller"),
                       ("slave", "robot arm, velocity loop and environment")):
        p = _subcommand(sub, role, f"run the {role} process ({what})", f"""
            One {role} on the wall clock over Zenoh, normally started by `tdpc-net demo`; on other hosts
            started by hand and begun by `tdpc-net start` (README, "More than one machine").  It waits
            for the start message of its session, runs the ticks it is given, and writes its records
            into --out.""", common_flags, cmd_endpoint)
        _add_process_args(p, drain_s=0.2, start_timeout_s=30.0)
        _add_scenario_args(p, duration=False)

    p = _subcommand(sub, "device", "run an emulated master device (the device contract's other end)", """
        The scenario's operator and master device as a process of their own, behind the device contract
        of docs/devices.md: it publishes the handle's state and displays the force the master sends, on a
        grid of its own, half a period after the master's.  `tdpc-net demo --set master.device=external`
        starts it; on another host start it by hand beside a master run with master.device = "external".
        The template of a real device's node.""", common_flags, cmd_device)
    _add_side_process_args(p, "device", start_timeout_s=30.0)
    p.add_argument("--period", type=float, metavar="S",
                   help="the device's own period (default: 1 ms, a haptic device's servo rate, or the scenario's "
                        "ΔT if shorter)")
    p.add_argument("--incarnation", type=int, default=0, metavar="K",
                   help="a device restarted into a running run: its report is <out>/device.K.json")
    _add_scenario_args(p, duration=False, controller=None)

    p = _subcommand(sub, "robot", "run the slave arm as a process of its own (the robot contract's other end)", """
        The scenario's slave plant — the built-in arm and environment, or a MuJoCo model (--mujoco MODEL) —
        as a process behind the robot contract of docs/devices.md: it publishes the arm's state and holds the
        velocity command the slave sends, on a grid of its own.  `tdpc-net demo --set slave.robot=external`
        starts it; on another host start it by hand beside a slave run with slave.robot = "external".""",
                    common_flags, cmd_robot)
    _add_side_process_args(p, "robot", start_timeout_s=30.0)
    p.add_argument("--mujoco", metavar="MODEL", help="a MuJoCo model as the arm: mujoco-spring, mujoco-contact, "
                   "mujoco-wrist or an XML file (slave.plant = mujoco; the mujoco extra)")
    p.add_argument("--period", type=float, metavar="S",
                   help="the robot's own period (default: 1 ms, or the scenario's ΔT if shorter)")
    p.add_argument("--incarnation", type=int, default=0, metavar="K",
                   help="a robot restarted into a running run: its report is <out>/robot.K.json")
    _add_scenario_args(p, duration=False, controller=None)

    p = _subcommand(sub, "operator", "serve the operator page: a person's command into a run, from a browser", """
        Serves a page on 127.0.0.1 (its address printed at start) where a person drags a handle with the
        mouse, a finger or the arrow keys; every sample goes to the run's master, whose hand model follows it
        (operator.excitation = live), and the page shows the force the operator would feel, the master's
        and the slave's positions and W.  `tdpc-net demo --operator web` starts it; for a run on several
        hosts start it beside the master (docs/devices.md).  It serves until the run's end.""",
                    common_flags, cmd_operator)
    p.add_argument("--http", default="127.0.0.1:0", metavar="HOST:PORT",
                   help="where the page listens (default: a free port of 127.0.0.1)")
    _add_side_process_args(p, "operator", start_timeout_s=60.0)

    p = _subcommand(sub, "relay", "run the delay relay (the network between master and slave)", """
        Subscribes to both directions and republishes every message at its due time according to a delay
        profile, recording the delay it applied to each; normally started by `tdpc-net demo`.""",
                    common_flags, cmd_relay)
    _add_profile(p, default="paper", help="the delay profile")
    _add_process_args(p, drain_s=0.3, start_timeout_s=30.0)
    p.add_argument("--rt", action="store_true",
                   help="its pacing thread under SCHED_FIFO, memory locked, where permitted (docs/runtime.md)")

    p = _subcommand(sub, "start", "start a run of master, slave and relay started elsewhere", """
        Waits for the three processes of --session (on other hosts, README "More than one machine") and
        publishes the start message: a tick grid a moment ahead on the realtime clock, the duration and
        the slave's playout delay (from --profile).  Exits 3 when they do not all come within
        --start-timeout.""", common_flags, cmd_start)
    _add_profile(p, default="paper", help="the relay's delay profile (the slave's playout delay comes from it)")
    p.add_argument("--start-timeout", type=float, default=60.0, metavar="S",
                   help="how long to wait for the three processes")
    transport.add_zenoh_args(p, session_required=True)
    _add_scenario_args(p, controller=None)

    p = _subcommand(sub, "certs", "a CA, a certificate per role and each role's Zenoh configuration", """
        Writes into DIR a certificate authority (kept if DIR has one), a certificate and key for each of
        master, slave, relay and launcher (common name = the role) and zenoh-<role>.json5: mutual TLS with
        that certificate and the run's access policy, under which each role may send only what it sends in
        a run (docs/faults.md, "Who may connect").  Give a process its file with --zenoh-config, or a demo
        the folder with --certs DIR.  Needs the openssl command.""", common_flags, cmd_certs)
    p.add_argument("folder", type=Path, metavar="DIR", help="where the CA, certificates and configurations go")
    p.add_argument("--host", action="append", default=[], metavar="ROLE=NAME[,NAME…]",
                   help="a host name or IP address the role is reached by, beside localhost (repeatable)")
    p.add_argument("--days", type=int, default=365, help="how long the certificates are valid")
    p.add_argument("--no-access-control", action="store_true",
                   help="mutual TLS only: any certified peer may publish on any key")

    p = _subcommand(sub, "soak", "every profile × controller as a real-time demo, judged; a report", """
        Runs each profile × controller as a real-time demo, one after another, judges each run (stable,
        passive, every message accounted for, no process lost, pacing, memory; tdpc_net/analysis/verdict.py) and
        writes report.md and report.json after every run, so that a stopped soak still leaves its report.
        Exits 1 when a run failed a check that is not a known limit of its profile and controller.""",
                    common_flags, cmd_soak)
    _add_profiles(p, "every shipped profile")
    _add_controllers(p, [DEFAULT_CONTROLLER])
    p.add_argument("--out", type=Path, metavar="DIR", help="recordings and logs (default: soak/<time>/)")
    p.add_argument("--report", type=Path, metavar="PATH.md",
                   help="the Markdown report (and PATH.json) (default: <out>/report.md)")
    _add_scenario_args(p, controller=None)

    p = _subcommand(sub, "compare", "controllers side by side on the same scenarios and profiles; a table each", """
        Runs every scenario × profile × controller offline (the simulator, the default) or in real time
        (--realtime, as soak runs them), one recording per cell, and prints a Markdown table per scenario
        and profile: stability, passivity, W_true, tracking, transparency, chatter, corrections, impulse,
        drift, identification error.  --sweep repeats the offline matrix over one scenario key on every
        profile given and draws where each controller stays stable and passive as an SVG per profile
        (<report>.svg for one, <report>-<profile>.svg for several).""",
                    common_flags, cmd_compare)
    _add_profiles(p, "paper")
    _add_controllers(p, CONTROLLERS_COMPARED)
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--offline", action="store_true", help="through the simulator (the default)")
    mode.add_argument("--realtime", action="store_true", help="as real-time demos (three processes each)")
    p.add_argument("--sweep", metavar="KEY=V1,V2,…",
                   help="offline: repeat over one scenario key (or round_trip_s) on each profile and draw an SVG")
    p.add_argument("--save-sweep", action="store_true", help="also record every sweep cell")
    p.add_argument("--out", type=Path, metavar="DIR", help="recordings (default: compare/<time>/)")
    p.add_argument("--report", type=Path, metavar="PATH.md",
                   help="the Markdown table (and PATH.json, PATH.svg) (default: <out>/comparison.md)")
    _add_scenario_args(p, controller=None, many=True)

    p = _subcommand(sub, "map", "a stability map: two axes × controllers × profiles, offline, cached", """
        Runs every cell of two axes — each a scenario key (environment.K, operator.B_h, …) or a delay
        (round_trip_s, tf_s, tb_s), as KEY=V1,V2,… or KEY=START:STOP:COUNT[:log] — for each controller,
        profile and seed, through the simulator, judged by the run's verdict (stable, passive on both
        energies; a cell stops once it is unstable, and one whose growth its duration cannot decide is
        judged on --verdict-window).  The cells run side by side (--jobs), or on a Dask cluster (--dask),
        and are cached in --out as they finish: a stopped map resumes, a finished one runs nothing.
        Writes every cell's metrics to <out>/cells.csv and <out>/cells.parquet (the command and scenario
        in its metadata) and <out>/summary.md, and draws each controller and profile as
        <out>/maps/<controller>-<profile>.png and .svg (with matplotlib: pip install 'tdpc-net[plot]');
        the same command again redraws them and runs nothing.""",
                    common_flags, cmd_map)
    p.add_argument("x", metavar="X", help="the first axis, e.g. round_trip_s=0:2:50")
    p.add_argument("y", metavar="Y", help="the second axis, e.g. environment.K=1:200:50:log")
    _add_profiles(p, "the scenario's constant delays")
    _add_controllers(p, [DEFAULT_CONTROLLER])
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="each cell of a profile over N seeds 0…N−1 (default: 1, the profile's own seed)")
    p.add_argument("--jobs", "-j", type=int, metavar="N",
                   help="cells side by side, each in its own process; with --dask local, its workers "
                        "(default: this machine's cores)")
    p.add_argument("--dask", metavar="ADDRESS|local",
                   help="run the cells on a Dask cluster: a scheduler's address (tcp://127.0.0.1:8786), or local "
                        "for a cluster of --jobs worker processes on 127.0.0.1 (needs the dask extra; "
                        "default: --jobs processes, no Dask)")
    p.add_argument("--out", type=Path, metavar="DIR", help="the map's folder (default: maps/<time>/)")
    p.add_argument("--verdict-window", type=float, metavar="S",
                   help="a cell whose growth its own duration cannot decide is run on to S seconds and "
                        "judged there; 0: off (default: 120 s; docs/maps.md)")
    p.add_argument("--layer", choices=list(LAYERS), default="tracking",
                   help="the pictures' second panel: the tracking error, or the lowest continuous energy "
                        "relative to the operator's input (default: tracking)")
    p.add_argument("--no-pictures", dest="pictures", action="store_false",
                   help="no <out>/maps/<controller>-<profile>.png/.svg (drawn when matplotlib is installed)")
    _add_scenario_args(p, controller=None)

    p = _subcommand(sub, "bench", "timing figures as one JSON object", """
        Times the master step (k = 50 and 500), the offline simulator at 10 and 1 ms and the recording's
        cost, and prints one JSON object; --realtime instead runs real demos at 1 ms and 10 ms and
        reports the relay's delay error and each process's pacing.""", common_flags, cmd_bench)
    p.add_argument("--repeats", type=int, default=5, help="simulator runs per ΔT (median reported)")
    p.add_argument("--duration", type=float, default=20.0, metavar="S", help="simulated seconds per run")
    p.add_argument("--realtime", action="store_true",
                   help="instead: relay accuracy and pacing of real demos at 1 ms and 10 ms")
    p.add_argument("--device", action="store_true",
                   help="instead: real demos with the built-in device model and with the emulated device "
                        "process, at 10 and 1 ms (--duration s each; docs/devices.md)")
    p.add_argument("--robot", action="store_true",
                   help="instead: real 1 ms demos with the built-in slave, the emulated robot process and the "
                        "MuJoCo robot (mujoco-spring): each one's step time and CPU share (--duration s each; "
                        "docs/devices.md)")
    p.add_argument("--dask", action="store_true",
                   help="instead: one map on a local Dask cluster of 1 worker, then 2, and on 1 and 2 local "
                        "processes (--duration s cells; needs the dask extra)")
    p.add_argument("--dask-cells", type=int, default=40, metavar="N", help="the --dask map's cells")
    p.add_argument("--map", action="store_true",
                   help="time tdpc-net map of round trip 0–2 s × K 1–200 N/m (log), ptdpc-anchored, beside the "
                        "same cells one by one through simulate (docs/maps.md, \"Speed\")")
    p.add_argument("--map-side", type=int, default=50, metavar="N", help="the --map map's values an axis")
    p.add_argument("--map-dt", type=float, default=0.01, metavar="S", help="the --map map's ΔT")
    p.add_argument("--duration-1ms", type=float, default=20.0, metavar="S", help="1 kHz demo length")
    p.add_argument("--duration-10ms", type=float, default=60.0, metavar="S", help="100 Hz demo length")
    return parser


#: what bad input raises; each becomes exit status 2 and one line naming what was wrong
BAD_INPUT = (ScenarioError, ProfileError, FileNotFoundError, ValueError)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    verbosity.configure(args.log_level)
    log.debug(f"tdpc-net {args.command}: " + ", ".join(f"{k}={v!r}" for k, v in sorted(vars(args).items())
                                                      if k not in ("func", "command")))
    try:
        # the scenario first: a bad one is named before any folder is made
        scenario = scenario_from_args(args) if hasattr(args, "set") else None
        check_outputs(args)
        return args.func(args, scenario)
    except BAD_INPUT as exc:
        log.error(str(exc))
        log.debug("where it was raised", exc_info=True)
        return exit_status.BAD_INPUT
    except KeyboardInterrupt:
        log.error("interrupted")
        return exit_status.INTERRUPTED
    except Exception:
        log.exception("unexpected error (a bug in tdpc-net: please report it with this traceback)")
        return exit_status.INTERNAL


if __name__ == "__main__":
    sys.exit(main())
