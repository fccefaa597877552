"""Master, relay and slave as three hosts: network namespaces joined by veth pairs.

The test creates the namespaces itself, with link-local addresses that exist
only inside them (169.254.77.0/29), runs each process in its own namespace
(``ip netns exec``) with Zenoh endpoints between them, starts the run with
``tdpc-net start`` from the relay's host, and removes everything afterwards.
Master and slave have no route to each other: the relay, a Zenoh router here,
is their only link, and they are its clients (README, "More than one machine").
"""

from __future__ import annotations

import json
import os
import signal
import subprocess

import pytest

from realrun import RERUN, verified
from tdpc_net.analysis import report
from tdpc_net.runtime.child import command

pytestmark = pytest.mark.netns         # needs root and network namespaces (tests/conftest.py)

CLI = command()


def ip(*args: str) -> None:
    p = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
    if p.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {p.stderr.strip()}")


@pytest.fixture
def hosts():
    """Three namespaces m — r — s; yields (names, addresses); deletes them (and their veths) after."""
    tag = os.urandom(2).hex()
    ns = {h: f"tdpc-{tag}-{h}" for h in ("master", "relay", "slave")}
    made = []
    try:
        for name in ns.values():
            ip("netns", "add", name)
            made.append(name)
    except (RuntimeError, FileNotFoundError) as exc:
        for name in made:
            ip("netns", "del", name)
        pytest.skip(f"network namespaces cannot be created here (needs root and iproute2): {exc}")
    addr = {"master": "169.254.77.1", "relay_m": "169.254.77.2", "relay_s": "169.254.77.5", "slave": "169.254.77.6"}
    try:
        for side, a, b in (("master", f"m{tag}", f"rm{tag}"), ("slave", f"s{tag}", f"rs{tag}")):
            ip("link", "add", a, "type", "veth", "peer", "name", b)
            ip("link", "set", a, "netns", ns[side])
            ip("link", "set", b, "netns", ns["relay"])
            ip("-n", ns[side], "addr", "add", f"{addr[side]}/30", "dev", a)
            ip("-n", ns["relay"], "addr", "add", f"{addr['relay_m' if side == 'master' else 'relay_s']}/30", "dev", b)
            ip("-n", ns[side], "link", "set", a, "up")
            ip("-n", ns["relay"], "link", "set", b, "up")
        for name in ns.values():
            ip("-n", name, "link", "set", "lo", "up")
        yield ns, addr
    finally:
        for name in made:
            ip("netns", "del", name)


def test_three_hosts_in_network_namespaces_run_the_teleoperator(hosts, tmp_path):
    ns, addr = hosts
    session = "hosts-" + os.urandom(3).hex()
    port = 7447
    relay_m, relay_s = f"tcp/{addr['relay_m']}:{port}", f"tcp/{addr['relay_s']}:{port}"
    cmds = {
        "relay": ["relay", "--mode", "router", "--listen", relay_m, "--listen", relay_s, "--profile", "paper"],
        "master": ["master", "--mode", "client", "--connect", relay_m],
        "slave": ["slave", "--mode", "client", "--connect", relay_s],
    }
    procs: dict[str, subprocess.Popen] = {}
    try:
        for role, cmd in cmds.items():
            procs[role] = subprocess.Popen(
                ["ip", "netns", "exec", ns[role], *CLI, *cmd, "--session", session, "--out", str(tmp_path / role)],
                stdout=subprocess.DEVNULL, stderr=open(tmp_path / f"{role}.log", "w"), start_new_session=True)
        start = subprocess.run(["ip", "netns", "exec", ns["relay"], *CLI, "start", "--session", session,
                                "--connect", relay_m, "--duration", "6", "--profile", "paper"],
                               capture_output=True, text=True, timeout=120)
        assert start.returncode == 0, start.stderr
        assert "fault" not in start.stderr, start.stderr
        for role, p in procs.items():
            assert p.wait(timeout=60) == 0, (tmp_path / f"{role}.log").read_text()
    finally:
        for p in procs.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
    reports = {r: json.loads((tmp_path / r / f"{r}.json").read_text()) for r in procs}
    assert reports["master"]["core"]["safe"] == 0 and reports["slave"]["core"]["safe"] == 0
    dirs = report.network_directions(reports)
    assert all(d["accounted"] and d["delivered"] > 500 for d in dirs.values()), dirs
    files = [tmp_path / role / f"{role}.rrd" for role in procs]
    for f in files:                                       # each host wrote its own recording
        verified(f)
    # one run: the three files merged, summarised as a demo's, with the hosts' own accounting
    merged = tmp_path / "run.rrd"
    p = subprocess.run([*CLI, "merge", *map(str, files), "--save", str(merged), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    rec = verified(merged)
    assert rec.name == "paper · ptdpc-anchored · 10 ms" and len(rec.columns("master")["n"]) == 600
    assert len(rec.series["/run/energy/W_true"]["W_true_J"]) == 600 - reports["slave"]["core"]["playout_ticks"]
    again = subprocess.run([*CLI, "report", str(merged), "--json"], capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    summary.pop("recording")
    assert json.loads(again.stdout) == summary
    assert summary["network_directions"] == dirs and summary["stable"] and summary["passive"]
    assert summary["timing"] == {r: reports[r]["timing"] for r in ("master", "slave")}
    # and Rerun's own merge of the same files summarises the same (the figures that do not depend on order)
    plain = tmp_path / "plain.rrd"
    subprocess.run([RERUN, "rrd", "merge", *map(str, files), "-o", str(plain)], check=True, capture_output=True,
                   timeout=120)
    by_rerun = json.loads(subprocess.run([*CLI, "report", str(plain), "--json"], capture_output=True, text=True,
                                         timeout=120, check=True).stdout)
    assert by_rerun == summary
