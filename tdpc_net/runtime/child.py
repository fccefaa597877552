"""The command line that starts another ``tdpc-net`` process (a demo's children, a soak's demos)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .verbosity import argv as verbosity_argv


def command(*argv: str) -> list[str]:
    """``tdpc-net ARGV…`` as this interpreter runs it.

    ``-P`` keeps the working directory off ``sys.path``: a folder named like a
    module of the package in the directory a run is started from cannot shadow
    the installed package in the children.
    """
    return [sys.executable, "-P", "-m", "tdpc_net", *argv]


def role_zenoh_config(args: argparse.Namespace, role: str) -> Path | None:
    """The Zenoh configuration file of ``role`` in a demo: its own from ``--certs DIR``
    (mutual TLS, docs/faults.md), else ``--zenoh-config`` (the same for every process), else none."""
    certs = getattr(args, "certs", None)
    if certs is not None:
        return certs / f"zenoh-{role}.json5"
    return args.zenoh_config


def process_command(role: str, args: argparse.Namespace, session: str, endpoints: dict[str, str],
                  out: Path, incarnation: int = 0) -> list[str]:
    """A process of a demo: its role, session, endpoints, run folder and incarnation (a restart)."""
    if role in ("device", "robot"):
        return _plant_command(role, args, session, endpoints, out, incarnation)
    if role == "operator":
        return _operator_command(args, session, endpoints, out)
    cmd = [*command(), role, "--session", session,
           "--listen", endpoints[role], "--out", str(out), "--start-timeout", str(args.start_timeout),
           "--recording-id", session, "--no-rrd", "--incarnation", str(incarnation), "--supervised",
           *verbosity_argv(args.log_level)]
    if role != "relay":
        cmd += ["--connect", endpoints["relay"]]
    conf = role_zenoh_config(args, role)
    if conf is not None:
        cmd += ["--zenoh-config", str(conf)]
    if getattr(args, "rt", None):
        cmd += ["--rt"]
    if role == "relay":
        cmd += ["--profile", args.profile]
    else:
        if args.scenario:
            cmd += ["--scenario", str(args.scenario)]
        for s in args.set:
            cmd += ["--set", s]
        if args.controller:
            cmd += ["--controller", args.controller]
        if args.dt is not None:
            cmd += ["--dt", repr(args.dt)]
    return cmd


def _plant_command(role: str, args: argparse.Namespace, session: str, endpoints: dict[str, str], out: Path,
                   incarnation: int) -> list[str]:
    """The emulated device (``tdpc-net device``, connected to the master, whose host it is on) or robot
    (``tdpc-net robot``, connected to the slave) of a demo."""
    side = "master" if role == "device" else "slave"
    cmd = [*command(), role, "--session", session, "--listen", endpoints[role],
           "--connect", endpoints[side], "--out", str(out), "--start-timeout", str(args.start_timeout),
           "--incarnation", str(incarnation), "--supervised", *verbosity_argv(args.log_level)]
    conf = role_zenoh_config(args, role)
    if conf is not None:
        cmd += ["--zenoh-config", str(conf)]
    if args.scenario:
        cmd += ["--scenario", str(args.scenario)]
    for s in args.set:
        cmd += ["--set", s]
    if args.dt is not None:
        cmd += ["--dt", repr(args.dt)]
    return cmd


def _operator_command(args: argparse.Namespace, session: str, endpoints: dict[str, str], out: Path) -> list[str]:
    """The operator page of a demo (``tdpc-net operator``): connected to the master, on loopback."""
    cmd = [*command(), "operator", "--session", session, "--listen", endpoints["operator"],
           "--connect", endpoints["master"], "--out", str(out), "--start-timeout", str(args.start_timeout),
           "--supervised", *verbosity_argv(args.log_level)]
    conf = role_zenoh_config(args, "operator")
    if conf is not None:
        cmd += ["--zenoh-config", str(conf)]
    return cmd
