"""The environment's force laws and its stiffness schedule, against their formulas."""

import math

import pytest

from tdpc_net.environment import HuntCrossley, SpringDamper, StiffnessSchedule, Wall, from_config
from tdpc_net.scenario import EnvironmentConfig, ScenarioError


@pytest.mark.parametrize("x, v", [(-0.01, 0.3), (0.0, -0.2), (0.0199, 1.0), (0.02, 0.5)])
def test_the_wall_pushes_nothing_outside_contact(x, v):
    w = Wall(K=2000.0, B=5.0, wall_x_m=0.02)
    assert w.force_N(x, v) == 0.0 and not w.in_contact(x)


@pytest.mark.parametrize("x, v", [(0.021, 0.3), (0.025, -0.2), (0.03, 0.0)])
def test_the_wall_inside_is_K_times_penetration_plus_B_v(x, v):
    w = Wall(K=2000.0, B=5.0, wall_x_m=0.02)
    assert w.force_N(x, v) == pytest.approx(2000.0 * (x - 0.02) + 5.0 * v, rel=1e-12)
    assert w.in_contact(x)


def test_the_wall_s_damper_may_pull_while_leaving_as_kelvin_voigt_says():
    assert Wall(K=2000.0, B=5.0, wall_x_m=0.0).force_N(1e-4, -1.0) == pytest.approx(0.2 - 5.0)


@pytest.mark.parametrize("x, v", [(0.021, 0.3), (0.03, -0.5), (0.05, 2.0)])
def test_hunt_crossley_is_its_formula(x, v):
    hc = HuntCrossley(K=3000.0, exponent=1.5, damping_s_per_m=0.4, wall_x_m=0.02)
    d = x - 0.02
    assert hc.force_N(x, v) == pytest.approx(3000.0 * d ** 1.5 * (1 + 0.4 * v), rel=1e-12)


def test_hunt_crossley_is_zero_at_the_surface_outside_and_never_pulls():
    hc = HuntCrossley(K=3000.0, exponent=1.5, damping_s_per_m=0.4, wall_x_m=0.02)
    assert hc.force_N(0.02, 5.0) == 0.0 and hc.force_N(0.01, 1.0) == 0.0
    assert hc.force_N(0.03, -10.0) == 0.0                  # 1 + α v < 0: it would pull; it does not
    assert hc.force_N(0.0200001, 0.0) == pytest.approx(3000.0 * 1e-7 ** 1.5, rel=1e-6)


def test_the_spring_damper_is_the_paper_s_and_always_in_contact():
    sd = from_config(EnvironmentConfig())
    assert sd == SpringDamper(5.0, 0.5) and sd.linear
    assert sd.force_N(-0.1, 0.2) == 5.0 * -0.1 + 0.5 * 0.2 and sd.in_contact(-1.0)
    assert not from_config(EnvironmentConfig(model="wall")).linear


def test_with_K_changes_only_the_stiffness():
    hc = HuntCrossley(K=1.0, exponent=2.0, damping_s_per_m=0.1, wall_x_m=0.3)
    assert hc.with_K(7.0) == HuntCrossley(K=7.0, exponent=2.0, damping_s_per_m=0.1, wall_x_m=0.3)
    assert Wall(1.0, 2.0, 3.0).with_K(5.0) == Wall(5.0, 2.0, 3.0)


def test_a_stiffness_step_takes_effect_at_the_first_tick_at_or_after_its_time():
    sched = StiffnessSchedule(5.0, [(0.1, 50.0), (0.25, 20.0)], dt_ns=10_000_000)
    assert [sched.at(m) for m in (0, 9, 10, 11, 24, 25, 1000)] == [5.0, 5.0, 50.0, 50.0, 50.0, 20.0, 20.0]
    assert sched.K_max == 50.0 and not sched.constant
    off_grid = StiffnessSchedule(5.0, [(0.105, 50.0)], dt_ns=10_000_000)
    assert off_grid.at(10) == 5.0 and off_grid.at(11) == 50.0
    assert StiffnessSchedule(5.0, [], dt_ns=10_000_000).constant


@pytest.mark.parametrize("steps, message", [
    ([[1.0, 5.0], [1.0, 6.0]], r"environment\.K_steps: the times must increase"),
    ([[1.0]], r"environment\.K_steps\[0\]: expected a pair"),
    ([[1.0, -5.0]], r"environment\.K_steps\[0\]\[1\]: must be >= 0"),
    ([[math.nan, 5.0]], r"environment\.K_steps\[0\]\[0\]: NaN"),
    ("soft", r"environment\.K_steps: expected a list of \[t_s, value\] pairs"),
])
def test_bad_stiffness_steps_are_named(steps, message):
    with pytest.raises(ScenarioError, match=message):
        EnvironmentConfig(K_steps=steps)


def test_an_unknown_model_is_named_with_the_choices():
    with pytest.raises(ScenarioError, match=r"environment\.model: unknown 'glass'; choose one of spring-damper, wall"):
        EnvironmentConfig(model="glass")
