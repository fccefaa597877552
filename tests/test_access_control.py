"""The run's access policy: what each role may send, as the rules say it (the policy's effect on real
processes is tests/test_multihost.py's)."""

from __future__ import annotations

from tdpc_net.runtime import access_control


def allowed(role: str, message: str, flow: str = "ingress") -> set[str]:
    """the key expressions ``role`` may ``message`` on, by the policy"""
    policy = access_control.policy()
    rules = {r["id"]: r for r in policy["rules"]}
    names = next(p["rules"] for p in policy["policies"] if p["subjects"] == [role])
    return {k for n in names if message in rules[n]["messages"] and flow in rules[n]["flows"]
            for k in rules[n]["key_exprs"]}


def test_each_endpoint_may_put_on_its_own_key_only():
    assert allowed("master", "put") == {"tdpc/*/fwd/tx", "tdpc/*/device/force", "tdpc/*/operator/display"}
    assert allowed("slave", "put") == {"tdpc/*/bwd/tx", "tdpc/*/robot/command"}
    assert allowed("robot", "put") == {"tdpc/*/robot/state"}
    assert allowed("launcher", "put") == {"tdpc/*/ctl/start"}
    assert allowed("device", "put") == {"tdpc/*/device/state"}       # docs/devices.md
    assert allowed("operator", "put") == {"tdpc/*/operator/intent"}


def test_each_role_subscribes_what_it_receives_and_holds_its_own_token():
    assert allowed("master", "declare_subscriber") == {"tdpc/*/bwd/rx", "tdpc/*/ctl/start", "tdpc/*/device/state",
                                                       "tdpc/*/operator/intent"}
    assert allowed("slave", "declare_subscriber") == {"tdpc/*/fwd/rx", "tdpc/*/ctl/start", "tdpc/*/robot/state"}
    assert allowed("robot", "declare_subscriber") == {"tdpc/*/robot/command", "tdpc/*/ctl/start"}
    assert allowed("device", "declare_subscriber") == {"tdpc/*/device/force", "tdpc/*/ctl/start"}
    assert allowed("operator", "declare_subscriber") == {"tdpc/*/operator/display", "tdpc/*/ctl/start"}
    for role in access_control.ROLES:
        assert allowed(role, "liveliness_token") == ({f"tdpc/*/alive/{r}" for r in access_control.ROLES}
                                                     if role == "relay" else {f"tdpc/*/alive/{role}"})
        assert allowed(role, "declare_liveliness_subscriber") == {"tdpc/*/alive/*"}


def test_only_the_launcher_answers_for_the_start_and_the_relay_forwards_everything():
    assert allowed("launcher", "declare_queryable") == allowed("launcher", "reply") == {"tdpc/*/ctl/start"}
    for role in ("master", "slave", "device", "operator", "robot"):
        assert allowed(role, "declare_queryable") == allowed(role, "reply") == set()
    every = {k for r in access_control.RULES.values() if "ingress" in r["flows"] for k in r["key_exprs"]}
    assert allowed("relay", "put") | allowed("relay", "liveliness_token") | allowed("relay", "declare_subscriber") \
        | allowed("relay", "declare_queryable") | allowed("relay", "declare_liveliness_subscriber") == every


def test_every_role_may_be_sent_the_run_and_nobody_else_anything():
    policy = access_control.policy()
    for role in access_control.ROLES:
        assert {m for m in access_control.MESSAGES if allowed(role, m, "egress") == {"tdpc/*/**"}} \
            == set(access_control.MESSAGES)
    assert policy["default_permission"] == "deny"
    assert [s["cert_common_names"] for s in policy["subjects"]] == [[r] for r in access_control.ROLES]
