"""``tdpc-net certs DIR``: a certificate authority, a certificate per role, and each role's Zenoh configuration.

What it writes (docs/faults.md, "Who may connect"):

* ``ca.pem``, ``ca.key`` — the run's CA (kept and reused when DIR already has one:
  re-running with more ``--host`` names reissues the roles' certificates only);
* ``<role>.pem``, ``<role>.key`` for each of :data:`access_control.ROLES` — EC P-256,
  common name = the role (what the access policy names), valid as server and as
  client, with ``localhost``, ``127.0.0.1`` and the role's ``--host`` names as
  subject alternative names (a process is reached by the name or address in its
  ``tls/<host>:<port>`` endpoint, and TLS checks it);
* ``zenoh-<role>.json5`` — mutual TLS with that certificate plus the run's access
  policy (:mod:`access_control`); ``--no-access-control`` leaves the policy out.

The files name each other by absolute path: copy DIR to the same path on every
host, or edit the paths.  The private keys are the run's credentials: a host
should get its own role's key only (and the CA key none).  The certificates are
made with the ``openssl`` command.
"""

from __future__ import annotations

import ipaddress
import json
import os
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from . import access_control


class CertificateError(ValueError):
    """openssl is missing or refused, or a ``--host`` is malformed."""


@dataclass(frozen=True)
class CertRequest:
    """What ``tdpc-net certs`` is asked for, validated."""

    folder: Path
    #: role → extra host names or addresses for its certificate
    hosts: dict[str, tuple[str, ...]] = field(default_factory=dict)
    days: int = 365
    access: bool = True

    def __post_init__(self) -> None:
        for role, names in self.hosts.items():
            if role not in access_control.ROLES:
                raise CertificateError(f"--host {role}=…: unknown role {role!r} "
                                       f"(one of {', '.join(access_control.ROLES)})")
            for name in names:
                subject_alt_name(name)
        if self.days < 1:
            raise CertificateError(f"--days {self.days}: must be at least 1")


def parse_hosts(values: list[str]) -> dict[str, tuple[str, ...]]:
    """``ROLE=NAME[,NAME…]`` flags as role → names."""
    out: dict[str, tuple[str, ...]] = {}
    for v in values:
        role, sep, names = v.partition("=")
        if not sep or not names:
            raise CertificateError(f"--host {v!r}: expected ROLE=NAME[,NAME…], e.g. relay=relay.lab")
        out[role] = out.get(role, ()) + tuple(n for n in names.split(",") if n)
    return out


def subject_alt_name(name: str) -> str:
    """``IP:…`` for an address, ``DNS:…`` for a host name."""
    try:
        return f"IP:{ipaddress.ip_address(name)}"
    except ValueError:
        pass
    if not name or any(c in name for c in " ,/:=\\\"'") or name.startswith("-"):
        raise CertificateError(f"--host …={name!r}: not a host name or an IP address")
    return f"DNS:{name}"


def _openssl(*args: str, cwd: Path) -> None:
    try:
        p = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True, timeout=60)
    except FileNotFoundError:
        raise CertificateError("tdpc-net certs needs the openssl command (Debian: apt install openssl)") from None
    if p.returncode != 0:
        raise CertificateError(f"openssl {args[0]} failed: {p.stderr.strip()}")


def make(req: CertRequest) -> dict[str, Path]:
    """Write the CA (unless DIR has one), the roles' certificates and configurations; role → config file."""
    d = req.folder.resolve()
    d.mkdir(parents=True, exist_ok=True)
    if shutil.which("openssl") is None:
        raise CertificateError("tdpc-net certs needs the openssl command (Debian: apt install openssl)")
    days = str(req.days)
    if not ((d / "ca.pem").is_file() and (d / "ca.key").is_file()):
        _openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
                 "-days", days, "-subj", "/CN=tdpc-net run CA", "-keyout", "ca.key", "-out", "ca.pem",
                 "-addext", "basicConstraints=critical,CA:TRUE", "-addext", "keyUsage=critical,keyCertSign,cRLSign",
                 cwd=d)
        os.chmod(d / "ca.key", 0o600)
    configs = {}
    for role in access_control.ROLES:
        names = ("localhost", "127.0.0.1", *req.hosts.get(role, ()))
        (d / f"{role}.ext").write_text(
            "basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\n"
            "extendedKeyUsage=serverAuth,clientAuth\n"
            f"subjectAltName={','.join(subject_alt_name(n) for n in dict.fromkeys(names))}\n", encoding="utf-8")
        _openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
                 "-subj", f"/CN={role}", "-keyout", f"{role}.key", "-out", f"{role}.csr", cwd=d)
        os.chmod(d / f"{role}.key", 0o600)
        _openssl("x509", "-req", "-in", f"{role}.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
                 "-days", days, "-extfile", f"{role}.ext", "-out", f"{role}.pem", cwd=d)
        (d / f"{role}.csr").unlink()
        (d / f"{role}.ext").unlink()
        conf = access_control.role_config(ca=str(d / "ca.pem"), certificate=str(d / f"{role}.pem"),
                                          private_key=str(d / f"{role}.key"), access=req.access)
        path = d / f"zenoh-{role}.json5"
        path.write_text(f"// the {role}'s Zenoh configuration: mutual TLS"
                        + (" and the run's access policy" if req.access else "")
                        + " (tdpc-net certs, docs/faults.md)\n" + json.dumps(conf, indent=2) + "\n", encoding="utf-8")
        configs[role] = path
    return configs


def role_configs(folder: Path) -> dict[str, Path]:
    """The configurations ``tdpc-net certs`` wrote into ``folder``, each checked to exist."""
    out = {}
    for role in access_control.ROLES:
        path = folder / f"zenoh-{role}.json5"
        if not path.is_file():
            raise FileNotFoundError(f"--certs {folder}: no {path.name} (write the folder with tdpc-net certs {folder})")
        out[role] = path
    return out
