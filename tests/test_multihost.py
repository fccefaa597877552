"""Master, relay and slave as three hosts: network namespaces joined by veth pairs.

The test creates the namespaces itself, with link-local addresses that exist
only inside them (169.254.77.0/29), runs each process in its own namespace
(``ip netns exec``) with Zenoh endpoints between them, starts the run with
``tdpc-net start`` from the relay's host, and removes everything afterwards.
Master and slave have no route to each other: the relay, a Zenoh router here,
is their only link, and they are its clients (README, "More than one machine").
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from realrun import RERUN, verified
from tdpc_net.analysis import report
from tdpc_net.runtime import access_control, certs
from tdpc_net.runtime.child import command

pytestmark = pytest.mark.netns         # needs root and network namespaces (tests/conftest.py)

CLI = command()
INTRUDER = Path(__file__).with_name("intruder.py")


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


def _wait_for_line(p: subprocess.Popen, line: str, *, timeout_s: float) -> None:
    """Read ``p``'s stderr until ``line`` (what it wrote before is dropped) or its end; fail after ``timeout_s``."""
    deadline, fd, seen = time.monotonic() + timeout_s, p.stderr.fileno(), b""
    with selectors.DefaultSelector() as sel:
        sel.register(fd, selectors.EVENT_READ)
        while time.monotonic() < deadline:
            if sel.select(timeout=max(deadline - time.monotonic(), 0.0)):
                got = os.read(fd, 4096)                  # the raw pipe: no buffer to hide a line in
                seen += got
                if not got or f"{line}\n".encode() in seen:   # its end (it could not connect), or ready
                    return
    raise AssertionError(f"{p.args}: no {line!r} within {timeout_s} s")


def run_on_three_hosts(ns, tmp_path, session: str, endpoints: dict[str, str], *, configs=None, duration_s=6,
                       beside=(), giving_up=()) -> tuple[dict[str, dict], list[dict]]:
    """Relay (a router on ``endpoints["relay_m"]`` and ``["relay_s"]``), master and slave (its clients)
    in their namespaces, begun by ``tdpc-net start`` from the relay's host; ``configs`` role → Zenoh
    configuration.  ``beside``: (namespace, argv) of processes started with them, the run begun once
    each is ready, sent SIGTERM once it has ended; ``giving_up``: the same for processes expected to give
    up on their own (a peer that cannot connect: it tries for its connect timeout while the run goes on),
    waited for after the run.  Each prints one JSON object.  Returns the run's reports and those objects,
    ``beside``'s then ``giving_up``'s."""
    conf = (lambda role: ["--zenoh-config", str(configs[role])]) if configs else (lambda role: [])
    cmds = {
        "relay": ["relay", "--mode", "router", "--listen", endpoints["relay_m"], "--listen", endpoints["relay_s"],
                  "--profile", "paper"],
        "master": ["master", "--mode", "client", "--connect", endpoints["relay_m"]],
        "slave": ["slave", "--mode", "client", "--connect", endpoints["relay_s"]],
    }
    procs: dict[str, subprocess.Popen] = {}
    others: list[subprocess.Popen] = []
    try:
        for role, cmd in cmds.items():
            procs[role] = subprocess.Popen(
                ["ip", "netns", "exec", ns[role], *CLI, *cmd, *conf(role), "--session", session,
                 "--out", str(tmp_path / role)],
                stdout=subprocess.DEVNULL, stderr=open(tmp_path / f"{role}.log", "w"), start_new_session=True)
        for host, argv in (*beside, *giving_up):
            others.append(subprocess.Popen(["ip", "netns", "exec", ns[host], *argv], stdout=subprocess.PIPE,
                                           stderr=subprocess.PIPE, text=True, start_new_session=True))
        for p in others[:len(beside)]:    # each is putting, or has given up, before the run begins
            _wait_for_line(p, "putting", timeout_s=60)
        start = subprocess.run(["ip", "netns", "exec", ns["relay"], *CLI, "start", "--session", session,
                                "--connect", endpoints["relay_m"], "--duration", str(duration_s), "--profile", "paper",
                                *conf("launcher")], capture_output=True, text=True, timeout=120)
        assert start.returncode == 0, start.stderr
        assert "fault" not in start.stderr, start.stderr
        for role, p in procs.items():
            assert p.wait(timeout=60) == 0, (tmp_path / f"{role}.log").read_text()
        printed = []
        for i, p in enumerate(others):
            if i >= len(beside):          # it gives up by itself; one still running is stopped, and says so
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.wait(timeout=30)
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
            out, err = p.communicate(timeout=60)
            assert p.returncode == 0, err
            printed.append(json.loads(out))
    finally:
        for p in [*procs.values(), *others]:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
    return {r: json.loads((tmp_path / r / f"{r}.json").read_text()) for r in procs}, printed


def test_three_hosts_in_network_namespaces_run_the_teleoperator(hosts, tmp_path):
    ns, addr = hosts
    session = "hosts-" + os.urandom(3).hex()
    port = 7447
    endpoints = {"relay_m": f"tcp/{addr['relay_m']}:{port}", "relay_s": f"tcp/{addr['relay_s']}:{port}"}
    reports, _ = run_on_three_hosts(ns, tmp_path, session, endpoints)
    assert reports["master"]["core"]["safe"] == 0 and reports["slave"]["core"]["safe"] == 0
    dirs = report.network_directions(reports)
    assert all(d["accounted"] and d["delivered"] > 500 for d in dirs.values()), dirs
    files = [tmp_path / role / f"{role}.rrd" for role in ("relay", "master", "slave")]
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


def stranger_config(pki, tmp_path) -> Path:
    """mutual TLS with a certificate the run's CA signed for a name that is none of the run's roles"""
    (pki / "observer.ext").write_text("basicConstraints=CA:FALSE\nextendedKeyUsage=clientAuth\n")
    for args in (("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-subj",
                  "/CN=observer", "-keyout", "observer.key", "-out", "observer.csr"),
                 ("x509", "-req", "-in", "observer.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
                  "-days", "1", "-extfile", "observer.ext", "-out", "observer.pem")):
        subprocess.run(["openssl", *args], cwd=pki, check=True, capture_output=True, timeout=60)
    path = tmp_path / "observer.json5"
    path.write_text(json.dumps(access_control.role_config(ca=str(pki / "ca.pem"), certificate=str(pki / "observer.pem"),
                                                          private_key=str(pki / "observer.key"), access=False)))
    return path


@pytest.mark.parametrize("access", [True, False], ids=["mtls-and-access-control", "mtls-only"])
def test_with_mutual_tls_and_access_control_only_the_run_s_processes_get_in(hosts, tmp_path, access):
    """Three hosts over mutual TLS with the configurations of ``tdpc-net certs``.  Beside the run, on
    the master's host: a peer without a client certificate, a peer the CA certified under another
    name, and one holding the master's own certificate; the last two put forged backward frames
    (the slave's session, a budget E_in_J = 100 J) on the slave's key for the whole run.  Without
    the access policy (the control) those frames get in, and the run's own checks count them."""
    ns, addr = hosts
    session = "mtls-" + os.urandom(3).hex()
    pki = tmp_path / "pki"
    made = subprocess.run([*CLI, "certs", str(pki), "--host", f"relay={addr['relay_m']},{addr['relay_s']}",
                           *([] if access else ["--no-access-control"])], capture_output=True, text=True, timeout=60)
    assert made.returncode == 0, made.stderr
    configs = certs.role_configs(pki)
    no_certificate = tmp_path / "no-certificate.json5"
    no_certificate.write_text(json.dumps({"transport": {"link": {"tls": {"root_ca_certificate": str(pki / "ca.pem")}}}}))
    endpoints = {"relay_m": f"tls/{addr['relay_m']}:7447", "relay_s": f"tls/{addr['relay_s']}:7447"}

    def intruder(config: Path, *puts: str) -> list[str]:
        return [sys.executable, str(INTRUDER), "--config", str(config), "--connect", endpoints["relay_m"],
                "--session", session, *(a for k in puts for a in ("--put", k))]

    reports, (stranger, member, uncertified) = run_on_three_hosts(
        ns, tmp_path, session, endpoints, configs=configs,
        beside=[("master", intruder(stranger_config(pki, tmp_path), "bwd/tx", "bwd/rx")),
                ("master", intruder(configs["master"], "bwd/tx"))],
        giving_up=[("master", intruder(no_certificate, "bwd/tx"))])
    # no client certificate: no connection
    assert uncertified["connected"] is False, uncertified
    # the certified ones were connected to the relay and put all through the run
    t0, end = reports["master"]["t0_ns"], reports["master"]["t0_ns"] + 6_000_000_000
    for peer in (stranger, member):
        assert peer["connected"] and peer["routers"] == 1, peer
        assert peer["first_put_ns"] < t0 and peer["last_put_ns"] > end and peer["sent"]["bwd/tx"] > 1000, peer
    relay, forged = reports["relay"], str(intruder_src())
    if not access:
        # the control: the forged frames reach the relay under their own identity, and the master hears
        # two senders on its key — the one it heard first is pinned, the other counted as a second source
        assert 0 < relay["received_by_src"]["bwd"][forged] <= stranger["sent"]["bwd/tx"] + member["sent"]["bwd/tx"]
        assert reports["master"]["rx"]["invalid_reasons"]["second source"] > 0
        assert stranger["heard"] > 500
        return
    # denied: the relay heard the slave alone on the slave's key, the master the relay alone on its own
    assert relay["received_by_src"]["bwd"] == {str(reports["slave"]["src"]): reports["slave"]["sent"]}
    assert relay["received_by_src"]["fwd"] == {str(reports["master"]["src"]): reports["master"]["sent"]}
    assert relay["invalid_reasons"] == {"fwd": {}, "bwd": {}}
    for role in ("master", "slave"):
        assert reports[role]["rx"]["invalid"] == 0 and reports[role]["rx"]["sender_restarts"] == 0
    # the stranger is sent nothing of the run; the master's certificate may subscribe what the master does
    assert stranger["heard"] == 0 and member["heard"] > 500
    # and the run was not touched
    assert reports["master"]["core"]["safe"] == 0 and reports["slave"]["core"]["safe"] == 0
    dirs = report.network_directions(reports)
    assert all(d["accounted"] and d["delivered"] > 500 for d in dirs.values()), dirs


def intruder_src() -> int:
    """the identity tests/intruder.py signs its frames with"""
    spec = importlib.util.spec_from_file_location("intruder", INTRUDER)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.SRC
