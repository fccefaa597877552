"""Who may say what on a run's keys: Zenoh's access control for mutual TLS (docs/faults.md, "Who may connect").

With mutual TLS every peer presents a certificate signed by the run's CA, and
Zenoh names it by its certificate's common name.  The run's roles are
:data:`ROLES`; each may send only what it sends in a run (docs/design.md §2.2):

* master: puts ``fwd/tx``, subscribes ``bwd/rx``;
* slave: puts ``bwd/tx``, subscribes ``fwd/rx``;
* relay: puts ``*/rx``, subscribes ``*/tx`` — and, being the run's network
  (a router between hosts), may forward whatever any role may send;
* launcher (``tdpc-net demo`` or ``tdpc-net start``): puts and answers
  ``ctl/start``;
* device (a master device's node, docs/devices.md): puts ``device/state``, subscribes
  ``device/force`` — which the master puts, as it subscribes ``device/state``;
* robot (a robot driver or physics engine at the slave, docs/devices.md): puts ``robot/state``,
  subscribes ``robot/command`` — which the slave puts, as it subscribes ``robot/state``;
* operator (a live command's source, docs/devices.md): puts ``operator/intent``, which the
  master subscribes, and subscribes ``operator/display``, which the master puts;
* every role holds its own liveliness token ``alive/<role>`` and watches the others'.

What a role may send is checked where the message comes in (``ingress``);
every role may be sent anything of the run (``egress``).  Everything else is
denied (``default_permission: deny``), for every peer — one with a CA-signed
certificate of another name is sent nothing and heard on nothing, and one of
the run's that steps outside its role is not heard there.  Every process that
has this policy in its configuration enforces it on its links; a denied
message is dropped, silently: Zenoh counts nothing the application can read.  Keys are ``tdpc/*/…``, so one policy serves every
session.
"""

from __future__ import annotations

from typing import Any

#: the run's roles, each a certificate common name
ROLES = ("master", "slave", "relay", "launcher", "device", "operator", "robot")

_ANY = "tdpc/*"


#: every kind of message Zenoh's access control tells apart
MESSAGES = ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
            "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"]


def _rule(rule_id: str, messages: list[str], *keys: str, flow: str = "ingress") -> dict[str, Any]:
    return {"id": rule_id, "messages": messages, "flows": [flow], "permission": "allow",
            "key_exprs": [f"{_ANY}/{k}" for k in keys]}


#: rule id → the rule; a role's policy is the rules named in :data:`RIGHTS`
RULES = {r["id"]: r for r in (
    _rule("master-sends", ["put"], "fwd/tx"),
    _rule("master-hears", ["declare_subscriber"], "bwd/rx", "device/state", "operator/intent"),
    _rule("master-displays", ["put"], "device/force", "operator/display"),
    _rule("slave-sends", ["put"], "bwd/tx"),
    _rule("slave-hears", ["declare_subscriber"], "fwd/rx", "robot/state"),
    _rule("slave-commands", ["put"], "robot/command"),
    _rule("relay-sends", ["put"], "fwd/rx", "bwd/rx"),
    _rule("relay-hears", ["declare_subscriber"], "fwd/tx", "bwd/tx"),
    _rule("device-sends", ["put"], "device/state"),
    _rule("device-hears", ["declare_subscriber"], "device/force"),
    _rule("operator-sends", ["put"], "operator/intent"),
    _rule("robot-sends", ["put"], "robot/state"),
    _rule("robot-hears", ["declare_subscriber"], "robot/command"),
    _rule("operator-hears", ["declare_subscriber"], "operator/display"),
    _rule("waits-for-start", ["declare_subscriber", "query"], "ctl/start"),
    _rule("starts", ["put", "declare_queryable", "reply"], "ctl/start"),
    _rule("watches", ["declare_liveliness_subscriber", "liveliness_query"], "alive/*"),
    *(_rule(f"{role}-alive", ["liveliness_token"], f"alive/{role}") for role in ROLES),
    _rule("hears-the-run", MESSAGES, "**", flow="egress"),
)}

_OWN = {
    "master": ("master-sends", "master-displays", "master-hears", "waits-for-start"),
    "slave": ("slave-sends", "slave-commands", "slave-hears", "waits-for-start"),
    "relay": ("relay-sends", "relay-hears", "waits-for-start"),
    "launcher": ("starts",),
    "device": ("device-sends", "device-hears", "waits-for-start"),
    "operator": ("operator-sends", "operator-hears", "waits-for-start"),
    "robot": ("robot-sends", "robot-hears", "waits-for-start"),
}

#: role → the rules it is allowed; the relay forwards for everyone, so it has them all
RIGHTS = {role: (*own, "watches", f"{role}-alive", "hears-the-run") for role, own in _OWN.items()}
RIGHTS["relay"] = tuple(RULES)


def policy() -> dict[str, Any]:
    """The ``access_control`` section of every role's Zenoh configuration."""
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": list(RULES.values()),
        "subjects": [{"id": role, "cert_common_names": [role]} for role in ROLES],
        "policies": [{"id": f"{role}-rights", "rules": list(RIGHTS[role]), "subjects": [role]}
                     for role in ROLES],
    }


def tls_section(*, ca: str, certificate: str, private_key: str) -> dict[str, Any]:
    """``transport.link.tls`` for mutual TLS: the run's CA, and one certificate both to accept
    connections and to open them with."""
    return {"root_ca_certificate": ca,
            "listen_certificate": certificate, "listen_private_key": private_key,
            "connect_certificate": certificate, "connect_private_key": private_key,
            "enable_mtls": True}


def role_config(*, ca: str, certificate: str, private_key: str, access: bool = True) -> dict[str, Any]:
    """A role's Zenoh configuration: mutual TLS with its certificate, and (``access``) the run's policy."""
    conf: dict[str, Any] = {"transport": {"link": {"tls": tls_section(ca=ca, certificate=certificate,
                                                                      private_key=private_key)}}}
    if access:
        conf["access_control"] = policy()
    return conf
