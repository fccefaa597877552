"""``tdpc-net start``: start one run of master, slave and relay that were started elsewhere.

For processes on other hosts (README, "More than one machine"): each of
``tdpc-net master|slave|relay`` was started on its host with ``--session``;
this command joins the session (``--connect`` to any of them, usually the
relay), waits for the three liveliness tokens, publishes ``start`` — the grid
start ``t0`` on the realtime clock, so the hosts' clocks must agree (NTP/PTP)
— answers a restarted process's request for it, and prints what happened
until the run is over.  Each process writes its own recording
(``<out>/<role>.rrd``) and report (``<out>/<role>.json``).
"""

from __future__ import annotations

import argparse
import logging
import threading
import time

from tdpc_net import profiles
from tdpc_net.scenario import Scenario, check_history

from . import exit_status, liveliness, signals, start_message, transport

log = logging.getLogger("tdpc_net.conductor")

START_MARGIN_S = 1.0
#: after the grid's end, how long the processes may take to finish and drop their tokens
END_GRACE_S = 10.0


def run(args: argparse.Namespace, scenario: Scenario) -> int:
    import zenoh

    profile = profiles.load(args.profile)             # the playout delay comes from the profile
    playout = profiles.playout_ticks(profile, scenario.dt_ns)
    check_history(scenario, profiles.max_round_trip_ticks(profile, scenario.dt_ns))
    keys = transport.Keys(args.session)
    stop = threading.Event()
    signals.install_stop_handlers(stop)
    with zenoh.open(transport.zenoh_config(args)) as z:
        watch = liveliness.PeerWatch(z, keys, transport.ROLES)
        starter = start_message.StartService(z, keys)
        log.info(f"session {args.session}: waiting for master, slave and relay")
        if not watch.wait_all(stop, args.start_timeout):
            missing = sorted(set(transport.ROLES) - watch.alive)
            log.error(f"start: no {', '.join(missing)} on session {args.session} within "
                      f"{args.start_timeout:g} s")
            return exit_status.NO_PEERS
        t0 = starter.start(dt_ns=scenario.dt_ns, n_ticks=scenario.n_ticks, playout_ticks=playout,
                           margin_s=START_MARGIN_S)
        log.info(f"running: t0 = {t0} ns (realtime), {scenario.n_ticks} ticks")
        end = t0 + scenario.n_ticks * scenario.dt_ns
        while not stop.is_set() and time.time_ns() < end + int(END_GRACE_S * 1e9):
            for role, up in watch.poll():
                t = (time.time_ns() - t0) / 1e9
                if up or time.time_ns() < end:
                    log.info(f"{'fault: ' if t > 0 else ''}{role} {'back' if up else 'lost'} at t = {t:.2f} s")
            if time.time_ns() >= end and not watch.alive:
                break
            stop.wait(0.05)
        starter.close()
        watch.close()
    log.info("stopped" if stop.is_set() else "done: every process finished")
    return exit_status.OK
