"""The demo over Zenoh TLS on loopback, with a certificate authority and a certificate the test makes."""

from __future__ import annotations

import json
import subprocess

import pytest

pytestmark = pytest.mark.realtime      # real processes over real Zenoh (tests/conftest.py)


def openssl(*args: str, cwd) -> None:
    p = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True, timeout=60)
    if p.returncode != 0:
        raise RuntimeError(f"openssl {' '.join(args)}: {p.stderr}")


@pytest.fixture
def tls_config(tmp_path):
    """A CA, a certificate for localhost signed by it, and the Zenoh config that uses them."""
    import shutil
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: this test makes its CA and certificate with it")
    d = tmp_path / "pki"
    d.mkdir()
    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=tdpc-test-ca",
            "-keyout", "ca.key", "-out", "ca.pem", cwd=d)
    openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", "/CN=localhost", "-keyout", "server.key",
            "-out", "server.csr", cwd=d)
    (d / "san.ext").write_text("subjectAltName=DNS:localhost\n")
    openssl("x509", "-req", "-in", "server.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
            "-days", "2", "-extfile", "san.ext", "-out", "server.pem", cwd=d)
    conf = tmp_path / "zenoh-tls.json5"
    conf.write_text(json.dumps({"transport": {"link": {"tls": {
        "root_ca_certificate": str(d / "ca.pem"),
        "listen_private_key": str(d / "server.key"),
        "listen_certificate": str(d / "server.pem")}}}}, indent=2))
    return conf


def test_the_demo_runs_over_tls_on_loopback(demo, tls_config):
    d = demo("--duration", "5", "--json", "--protocol", "tls", "--zenoh-config", str(tls_config))
    d.wait_line(r"^relay pid \d+ on tls/localhost:\d+")
    rc, out = d.finish(timeout=90)
    m = json.loads(out)
    assert rc == 0 and m["stable"], m.get("events")
    assert all(x["accounted"] and x["delivered"] > 400 for x in m["network_directions"].values())


def test_tls_without_its_config_is_refused_before_anything_starts(demo):
    d = demo("--duration", "5", "--protocol", "tls")
    rc, _ = d.finish(timeout=30)
    assert rc == 2
    assert any("give --zenoh-config FILE with the TLS certificates" in line for line in d.lines)


def test_the_demo_runs_over_mutual_tls_with_each_role_s_certificate_and_the_access_policy(demo, tmp_path):
    from tdpc_net.runtime import certs
    import shutil
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: tdpc-net certs makes its certificates with it")
    certs.make(certs.CertRequest(folder=tmp_path / "pki"))
    d = demo("--duration", "5", "--json", "--certs", str(tmp_path / "pki"))
    for role in ("master", "slave", "relay"):
        d.wait_line(rf"^{role} pid \d+ on tls/localhost:\d+")
    rc, out = d.finish(timeout=90)
    m = json.loads(out)
    assert rc == 0 and m["stable"] and m["passive"], m.get("events")
    assert all(x["accounted"] and x["delivered"] > 400 for x in m["network_directions"].values())


def test_certs_and_a_zenoh_config_together_are_refused(demo, tmp_path, tls_config):
    d = demo("--duration", "5", "--certs", str(tmp_path), "--zenoh-config", str(tls_config))
    rc, _ = d.finish(timeout=30)
    assert rc == 2
    assert any("leave out --zenoh-config" in line for line in d.lines)


def test_the_emulated_device_runs_over_mutual_tls_with_its_own_role(demo, tmp_path):
    """The device's certificate and rights: it puts its state, the master the force (docs/devices.md)."""
    from tdpc_net.runtime import certs
    import shutil
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: tdpc-net certs makes its certificates with it")
    certs.make(certs.CertRequest(folder=tmp_path / "pki"))
    d = demo("--duration", "4", "--json", "--certs", str(tmp_path / "pki"), "--set", "master.device=external")
    d.wait_line(r"^device pid \d+ on tls/localhost:\d+")
    rc, out = d.finish(timeout=90)
    m = json.loads(out)
    dev = m["device"]
    assert rc == 0 and m["stable"] and m["passive"], m.get("events")
    assert dev["master"]["states"] >= 0.9 * 4000 and dev["master"]["rx"]["invalid"] == 0
    assert dev["process"]["rx"]["received"] == dev["master"]["sent"] == 400
