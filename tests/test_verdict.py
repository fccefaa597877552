"""The soak verdict: each check against a hand-made summary."""

import pytest

from tdpc_net import profiles
from tdpc_net.analysis.verdict import Bounds, judge, known_limits


def summary(**over):
    s = {"duration_s": 60.0, "dt_s": 0.01, "stable": True, "peak_v_m_mps": 0.2, "peak_v_s_mps": 0.3,
         "v_growth_last_vs_second_quarter": 1.0, "min_W_true_J": -0.001, "E_in_m_J": 0.2,
         "min_E_cont_J": -0.0005, "min_E_cont_t_s": 12.5,
         "stopped_early": False,
         "network_directions": {"fwd": {"accounted": True}, "bwd": {"accounted": True}},
         "events": ["started all three, t0 = 1"],
         "timing": {r: {"missed_fraction": 0.001, "period_error_us": {"p99": 800.0}} for r in ("master", "slave")},
         "memory": {r: {"growth_mib_per_h": 12.0} for r in ("master", "slave", "relay")}}
    s.update(over)
    return s


def test_a_good_run_passes_every_check():
    v = judge(summary())
    assert v["passed"] and set(v["checks"]) == {"stable", "passive", "accounted", "processes", "timing", "memory"}


def test_the_passivity_bound_is_1_mJ_or_1_percent_of_the_operator_s_input():
    b = Bounds()
    assert b.passive_bound_J(0.0) == -1e-3 and b.passive_bound_J(0.05) == -1e-3
    assert b.passive_bound_J(0.5) == pytest.approx(-5e-3)
    assert not judge(summary(min_W_true_J=-0.003, E_in_m_J=0.2))["checks"]["passive"][0]    # bound −2 mJ
    assert judge(summary(min_W_true_J=-0.003, E_in_m_J=0.5))["checks"]["passive"][0]        # bound −5 mJ
    assert judge(summary(E_in_m_J=None))["checks"]["passive"][1].endswith("(bound -0.0010 J)")


@pytest.mark.parametrize("over, below", [
    ({"min_W_true_J": -0.003}, "W_true below"),
    ({"min_E_cont_J": -0.003}, "E_cont below"),
    ({"min_W_true_J": -0.003, "min_E_cont_J": -0.004}, "W_true and E_cont below"),
])
def test_passive_needs_both_the_sampled_and_the_continuous_energy_above_the_bound(over, below):
    ok, why = judge(summary(**over))["checks"]["passive"]     # bound −2 mJ
    assert not ok and why.endswith(below), why
    assert "min E_cont" in why and "at 12.5 s" in why


def test_a_summary_without_the_continuous_minimum_is_no_pass():
    s = summary()
    del s["min_E_cont_J"]
    assert not judge(s)["checks"]["passive"][0]


@pytest.mark.parametrize("over, check", [
    ({"stable": False}, "stable"),
    ({"network_directions": {"fwd": {"accounted": False}, "bwd": {"accounted": True}}}, "accounted"),
    ({"network_directions": {}}, "accounted"),
    ({"events": ["slave exited with status -9"]}, "processes"),
    ({"events": ["fault: slave lost (liveliness) at t = 3.00 s"]}, "processes"),
    ({"memory": {"relay": {"growth_mib_per_h": 300.0}}}, "memory"),
    ({"events": ["relay killed after 1 s"]}, "processes"),
    ({"stopped_early": True}, "processes"),
    ({"timing": {"master": {"missed_fraction": 0.02, "period_error_us": {"p99": 100.0}}}}, "timing"),
    ({"timing": {"master": {"missed_fraction": 0.0, "period_error_us": {"p99": 10001.0}}}}, "timing"),
    ({"timing": {"master": None}}, "timing"),
    ({"timing": {}}, "timing"),
])
def test_each_broken_promise_fails_its_check_alone(over, check):
    v = judge(summary(**over))
    assert not v["passed"]
    assert [k for k, (ok, _) in v["checks"].items() if not ok] == [check]


def test_a_missing_number_read_back_as_null_fails_its_check():
    v = judge(summary(min_W_true_J=None, v_growth_last_vs_second_quarter=None))
    assert [k for k, (ok, _) in v["checks"].items() if not ok] == ["passive"]
    assert v["checks"]["passive"][1].startswith("min W_true nan J")


def test_a_run_without_metrics_fails_with_its_error():
    v = judge({"error": "no report from slave", "events": []})
    assert not v["passed"] and v["checks"] == {"processes": (False, "no report from slave")}


def test_bounds_are_validated():
    with pytest.raises(ValueError, match=r"missed_fraction_max = -1: must be a number ≥ 0"):
        Bounds(missed_fraction_max=-1)


def test_memory_judges_the_paced_processes_only_and_says_when_a_run_is_too_short():
    launcher = judge(summary(memory={"master": {"growth_mib_per_h": 10.0}, "launcher": {"growth_mib_per_h": 900.0}}))
    assert launcher["checks"]["memory"][0] and "launcher +900 MiB/h" in launcher["checks"]["memory"][1]
    master = judge(summary(memory={"master": {"growth_mib_per_h": 300.0}, "launcher": {"growth_mib_per_h": 12.0}}))
    assert master["checks"]["memory"] == (False, "master +300 MiB/h, launcher +12 MiB/h (bound 256)")
    short = judge(summary(memory={"master": {"growth_mib_per_h": None}}))
    assert short["checks"]["memory"] == (True, "master — MiB/h (run too short to judge)")


def test_no_limit_is_known_for_the_default_controller():
    assert not any(known_limits(p, "ptdpc-anchored") for p in profiles.shipped())


def test_a_known_limit_fails_its_check_as_expected_and_nothing_else_is_excused():
    known = {"passive": "a limit measured elsewhere"}
    v = judge(summary(min_W_true_J=-0.04), known=known)
    assert not v["passed"] and v["as_expected"] and set(v["known"]) == {"passive"}
    v = judge(summary(min_W_true_J=-0.04, stable=False), known=known)
    assert not v["as_expected"]                      # an unstable run is not excused by it
    v = judge(summary(min_W_true_J=-0.04))
    assert not v["as_expected"] and v["known"] == {}  # elsewhere the same figure is a failure
    assert judge(summary(), known=known) == {**judge(summary()), "known": {}}
