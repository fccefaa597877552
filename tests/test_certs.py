"""``tdpc-net certs``: the CA, the roles' certificates and their Zenoh configurations, checked with openssl and Zenoh."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from tdpc_net.runtime import access_control, certs
from tdpc_net.runtime.child import command

if shutil.which("openssl") is None:
    pytest.skip("openssl is not installed: tdpc-net certs makes its certificates with it", allow_module_level=True)


def openssl(*args: str) -> str:
    return subprocess.run(["openssl", *args], capture_output=True, text=True, check=True, timeout=60).stdout


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    d = tmp_path_factory.mktemp("pki")
    return d, certs.make(certs.CertRequest(folder=d, hosts={"relay": ("relay.lab", "169.254.77.2")}))


def test_every_role_gets_a_certificate_the_ca_signed_with_its_name(pki):
    d, configs = pki
    assert list(configs) == list(access_control.ROLES)
    for role in access_control.ROLES:
        assert f"{d / role}.pem: OK" in openssl("verify", "-CAfile", str(d / "ca.pem"), str(d / f"{role}.pem"))
        text = openssl("x509", "-in", str(d / f"{role}.pem"), "-noout", "-subject", "-ext",
                       "subjectAltName,extendedKeyUsage")
        assert f"CN = {role}" in text and "TLS Web Server Authentication, TLS Web Client Authentication" in text
        names = "DNS:localhost, IP Address:127.0.0.1" + (", DNS:relay.lab, IP Address:169.254.77.2"
                                                          if role == "relay" else "")
        assert names in text, (role, text)
        assert (d / f"{role}.key").stat().st_mode & 0o077 == 0          # the key is its owner's alone
    assert (d / "ca.key").stat().st_mode & 0o077 == 0


def test_a_role_s_configuration_is_mutual_tls_with_its_certificate_and_the_policy_zenoh_accepts(pki):
    import zenoh
    d, configs = pki
    conf = json.loads(configs["slave"].read_text().split("\n", 1)[1])
    assert conf["transport"]["link"]["tls"] == {
        "root_ca_certificate": str(d / "ca.pem"), "enable_mtls": True,
        "listen_certificate": str(d / "slave.pem"), "listen_private_key": str(d / "slave.key"),
        "connect_certificate": str(d / "slave.pem"), "connect_private_key": str(d / "slave.key")}
    assert conf["access_control"] == access_control.policy()
    zconf = zenoh.Config.from_file(str(configs["slave"]))      # Zenoh reads it (comment and all)
    assert json.loads(zconf.get_json("access_control/default_permission")) == "deny"


def test_a_second_run_keeps_the_ca_and_reissues_the_roles(tmp_path):
    first = certs.make(certs.CertRequest(folder=tmp_path))
    ca = (tmp_path / "ca.pem").read_bytes()
    old = (tmp_path / "master.pem").read_bytes()
    assert certs.make(certs.CertRequest(folder=tmp_path, hosts={"master": ("m.lab",)})) == first
    assert (tmp_path / "ca.pem").read_bytes() == ca and (tmp_path / "master.pem").read_bytes() != old
    assert "DNS:m.lab" in openssl("x509", "-in", str(tmp_path / "master.pem"), "-noout", "-ext", "subjectAltName")


def test_mutual_tls_only_leaves_the_policy_out(tmp_path):
    configs = certs.make(certs.CertRequest(folder=tmp_path, access=False))
    assert "access_control" not in json.loads(configs["relay"].read_text().split("\n", 1)[1])


@pytest.mark.parametrize("hosts, message", [
    (["relay"], "--host 'relay': expected ROLE=NAME"),
    (["viewer=v.lab"], "unknown role 'viewer'"),
    (["relay=a b"], "not a host name or an IP address"),
])
def test_a_bad_host_is_named(tmp_path, hosts, message):
    with pytest.raises(certs.CertificateError, match=message):
        certs.CertRequest(folder=tmp_path, hosts=certs.parse_hosts(hosts))


def test_the_command_writes_the_folder_and_a_demo_needs_all_of_it(tmp_path):
    p = subprocess.run([*command(), "certs", str(tmp_path / "pki"), "--host", "relay=r.lab"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines() == [f"{r}: {tmp_path / 'pki' / f'zenoh-{r}.json5'}" for r in access_control.ROLES]
    (tmp_path / "pki" / "zenoh-launcher.json5").unlink()
    d = subprocess.run([*command(), "demo", "--certs", str(tmp_path / "pki")], capture_output=True, text=True, timeout=60)
    assert d.returncode == 2 and "no zenoh-launcher.json5" in d.stderr
    bad = subprocess.run([*command(), "certs", str(tmp_path / "x"), "--host", "nobody=n"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown role 'nobody'" in bad.stderr


def test_a_process_told_nowhere_to_listen_listens_over_tls_on_localhost_under_mutual_tls(pki):
    from tdpc_net.runtime import transport
    _, configs = pki
    given = {}
    for role in ("master", None):
        conf = transport.session_config(file=configs[role] if role else None, mode="client", listen=None,
                                        connect=[], connect_timeout_ms=0)
        given[role] = json.loads(conf.get_json("listen/endpoints"))
    assert given == {"master": ["tls/localhost:0"], None: ["tcp/127.0.0.1:0"]}
