import math

import pytest

from tdpc_net import scenario as sc
from tdpc_net.scenario import Scenario, ScenarioError


def test_shipped_paper_file_is_the_defaults_and_lists_every_key():
    import tomllib
    assert sc.load(sc.paper_default_path()) == Scenario()
    written = tomllib.loads(sc.paper_default_path().read_text(encoding="utf-8"))
    assert isinstance(written.pop("description"), str)            # the line of `tdpc-net scenarios`
    # every key with a value (TOML has no null: an optional key is a comment there)
    expected = {k: {key for key, val in v.items() if val is not None} for k, v in sc.to_dict(Scenario()).items()}
    assert {k: set(v) for k, v in written.items()} == expected


def test_defaults_are_the_design_scenario():
    s = Scenario()
    assert (s.operator.amplitude_mps, s.operator.frequency_hz) == (0.24, 2.0)
    assert (s.environment.K, s.environment.B) == (5.0, 0.5)
    assert (s.master.mass_kg, s.slave.mass_kg, s.slave.Kp, s.slave.Ki) == (0.2, 0.5, 30.0, 300.0)
    assert (s.operator.B_h, s.operator.K_h) == (0.6, 10.0)
    assert (s.timing.dt_s, s.delay.tf_s, s.delay.tb_s) == (0.01, 0.2, 0.3)
    assert s.controller.name == "ptdpc-anchored"
    F = 5.0 * 0.24 / (2 * math.pi * 2.0) + 0.5 * 0.24            # K·x_a + B·a, the force the command asks
    assert s.limits == (10 * F, 10 * F, 2 * 0.24, 0.25)
    paper = s.with_overrides({"controller.name": "ptdpc-deriv"})
    assert paper.limits == (2.0, 2.0, 0.5, math.inf)               # the paper's stated caps, no loop guard
    assert paper.with_overrides({"controller.derived_caps": True}).limits[:3] == s.limits[:3]


def test_integer_timing_is_robust_to_float_noise():
    s = Scenario()  # 0.2 / 0.01 = 20.000000000000004 in floats
    assert s.playout_ticks == 20 and s.round_trip_ticks == 50 and s.n_ticks == 2000
    s = s.with_overrides({"timing.dt_s": 0.001})
    assert s.playout_ticks == 200 and s.round_trip_ticks == 500 and s.n_ticks == 20000
    assert s.with_overrides({"delay.tf_s": 0.205}).playout_ticks == 205
    assert Scenario().with_overrides({"delay.tf_s": 0.205}).playout_ticks == 21


def test_override_replaces_and_validates():
    s = Scenario().with_overrides({"slave.Kp": 40, "controller.name": "tdpa"})
    assert s.slave.Kp == 40.0 and isinstance(s.slave.Kp, float)
    assert s.controller.name == "tdpa"
    assert Scenario().slave.Kp == 30.0  # frozen: the default is untouched


@pytest.mark.parametrize("text, expected", [
    ("slave.Kp=40", ("slave.Kp", 40)),
    ("controller.eps_f2=1e-3", ("controller.eps_f2", 1e-3)),
    ("controller.v_pc_max_mps=inf", ("controller.v_pc_max_mps", math.inf)),
    ("controller.name=tdpa", ("controller.name", "tdpa")),
    ('controller.name="ptdpc"', ("controller.name", "ptdpc")),
    ("estimator.theta0=[0,0,0,1,0,0]", ("estimator.theta0", [0, 0, 0, 1, 0, 0])),
])
def test_parse_override(text, expected):
    assert sc.parse_override(text) == expected


@pytest.mark.parametrize("overrides, match", [
    ({"slave.Kq": 1}, r"unknown key 'slave\.Kq'.*\[slave\] has mass_kg, Kp, Ki"),
    ({"nosuch.x": 1}, r"unknown key 'nosuch\.x'"),
    ({"slave.mass_kg": -0.5}, r"slave\.mass_kg: must be > 0"),
    ({"master.mass_kg": 0}, r"master\.mass_kg: must be > 0"),
    ({"slave.Kp": "high"}, r"slave\.Kp: expected a number, got 'high'"),
    ({"slave.Kp": True}, r"slave\.Kp: expected a number"),
    ({"slave.Kp": math.nan}, r"slave\.Kp: NaN is not allowed"),
    ({"environment.K": math.inf}, r"environment\.K: inf is not allowed"),
    ({"controller.v_pc_max_mps": -math.inf}, r"controller\.v_pc_max_mps: -inf is not allowed"),
    ({"controller.name": "smith"}, r"controller\.name: unknown controller 'smith'"),
    ({"wave.b_Nspm": 0.0}, r"wave\.b_Nspm: must be > 0"),
    ({"predictor.history_ticks": 100.5}, r"predictor\.history_ticks: expected an integer"),
    ({"estimator.theta0": [0, 0]}, r"estimator\.theta0: expected 6 numbers"),
    ({"delay.tf_s": -0.1}, r"delay\.tf_s: must be >= 0"),
])
def test_bad_values_name_the_key(overrides, match):
    with pytest.raises(ScenarioError, match=match):
        Scenario().with_overrides(overrides)


@pytest.mark.parametrize("text, message", [
    ("[slave]\nmass_kg = -1.0\n", r"bad\.toml: slave\.mass_kg: must be > 0, got -1\.0"),
    ("[slave]\nmass = 1.0\n", r"bad\.toml: unknown key 'slave\.mass'"),
    ("[robot]\nmass_kg = 1.0\n", r"bad\.toml: unknown section \[robot\]"),
    ("[slave\n", r"bad\.toml: not valid TOML"),
])
def test_file_errors_name_the_file_and_key(tmp_path, text, message):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(ScenarioError, match=message):
        sc.load(bad)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(ScenarioError, match=r"unknown scenario '.*missing\.toml': not a shipped scenario \(.*\) and no such file"):
        sc.load(tmp_path / "missing.toml")


def test_partial_file_keeps_other_defaults(tmp_path):
    f = tmp_path / "soft.toml"
    f.write_text("[environment]\nK = 50\n")
    s = sc.load(f)
    assert s.environment.K == 50.0 and s.environment.B == 0.5 and s.slave == Scenario().slave


def test_describe_lists_every_key_with_unit():
    keys = {row[0] for row in sc.describe()}
    assert {"slave.Kp", "controller.eps_f2", "delay.playout_ticks"} <= keys
    assert all(row[2] for row in sc.describe())


def test_cross_checks_of_timing_playout_and_history(tmp_path):
    with pytest.raises(ScenarioError, match=r"delay\.playout_ticks = 5 is less than Tf/ΔT = 20"):
        Scenario().with_overrides({"delay.playout_ticks": 5})
    with pytest.raises(ScenarioError, match=r"predictor\.history_ticks = 4096 is too short for a round "
                                            r"trip of 5000 ticks.*at least 5008"):
        Scenario().with_overrides({"timing.dt_s": 0.0001})
    assert Scenario().with_overrides({"timing.dt_s": 0.0001, "predictor.history_ticks": 5008})
    with pytest.raises(ScenarioError, match=r"timing\.duration_s: 1e\+07 s at ΔT = 0\.01 s is 1000000000 ticks"):
        Scenario().with_overrides({"timing.duration_s": 1e7})
    with pytest.raises(ScenarioError, match=r"operator\.frequency_hz: must be <= 1000"):
        Scenario().with_overrides({"operator.frequency_hz": 1e308})
    bad = tmp_path / "latin1.toml"
    bad.write_bytes("[slave]\n# caf\xe9\n".encode("latin-1"))
    with pytest.raises(ScenarioError, match=r"latin1\.toml: not UTF-8 text"):
        sc.load(bad)


def test_keys_that_moved_to_their_own_section_still_read():
    from tdpc_net import scenario as sc
    old = {"controller": {"name": "wave", "wave_b_Nspm": 2.0, "wave_filter_hz": 3.0, "alpha_s_cutoff_hz": 7.0}}
    s = sc.from_dict(old)
    assert (s.wave.b_Nspm, s.wave.filter_hz, s.table1.alpha_s_cutoff_hz) == (2.0, 3.0, 7.0)
    assert Scenario().with_overrides({"controller.wave_b_Nspm": 4.0}).wave.b_Nspm == 4.0
    with pytest.raises(sc.ScenarioError, match=r"controller\.wave_b_Nspm and wave\.b_Nspm are the same key"):
        sc.from_dict({"controller": {"wave_b_Nspm": 2.0}, "wave": {"b_Nspm": 1.0}})


def test_the_random_walk_is_a_rate_and_the_per_tick_value_is_its_decimal_product():
    s = Scenario()
    assert s.estimator.R1_per_s == 1e-5 and s.R1_per_tick == 1e-7          # to the last bit
    assert s.with_overrides({"timing.dt_s": 0.001}).R1_per_tick == 1e-8
    assert 1e-5 * 0.01 != 1e-7                                              # why the product is decimal


def test_an_old_per_tick_R1_keeps_its_meaning_at_its_own_dt():
    old = sc.from_dict({"estimator": {"R1": 1e-7}, "timing": {"dt_s": 0.001}})
    assert old.estimator.R1_per_s == 1e-4 and old.R1_per_tick == 1e-7
    assert sc.from_dict({"estimator": {"R1": 1e-7}}).estimator == Scenario().estimator
    assert Scenario().with_overrides({"estimator.R1": 1e-9}).estimator.R1_per_s == 1e-7
    with pytest.raises(ScenarioError, match=r"give estimator.R1_per_s or the older estimator.R1, not both"):
        sc.from_dict({"estimator": {"R1": 1e-7, "R1_per_s": 1e-5}})
    with pytest.raises(ScenarioError, match=r"estimator.R1: expected a finite number ≥ 0, got 'x'"):
        sc.from_dict({"estimator": {"R1": "x"}})


def test_the_old_absolute_passive_tolerance_is_the_floor_of_the_relative_bound():
    old = sc.from_dict({"metrics": {"passive_tolerance_J": 0.02}})
    assert (old.metrics.passive_floor_J, old.metrics.passive_fraction) == (0.02, 0.01)
    assert Scenario().with_overrides({"metrics.passive_tolerance_J": 0.005}).metrics.passive_floor_J == 0.005


def test_the_controller_s_own_defaults_follow_its_name_and_a_setting_overrides_them():
    s = Scenario()
    assert (s.controller.derived_caps, s.controller.loop_gain_max) == (None, None)
    deriv = s.with_overrides({"controller.name": "ptdpc-deriv"})
    assert deriv.limits.loop_gain_max == math.inf and deriv.limits.f_max_N == 2.0
    assert deriv.with_overrides({"controller.loop_gain_max": 0.5}).limits.loop_gain_max == 0.5
    assert s.with_overrides({"controller.derived_caps": False}).limits[:3] == (2.0, 2.0, 0.5)
    with pytest.raises(ScenarioError, match=r"controller.loop_gain_max: must be > 0, got 0"):
        s.with_overrides({"controller.loop_gain_max": 0})
    with pytest.raises(ScenarioError, match=r"controller.derived_caps: expected true or false, got 1"):
        s.with_overrides({"controller.derived_caps": 1})
