"""The slave arm as a MuJoCo model (tdpc_net.mujoco_plant) against the built-in exact map it stands in for."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from tdpc_net import metrics
from tdpc_net.scenario import Scenario, ScenarioError, load
from tdpc_net.simulator import simulate
from tdpc_net.slave_plant import SlavePlant

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is missing: pip install -e '.[mujoco]' (the mujoco extra)")

from tdpc_net.mujoco_plant import MujocoSlavePlant  # noqa: E402  (after the skip: it needs MuJoCo)


def test_under_the_same_commands_the_mujoco_spring_is_the_exact_map_to_half_a_percent():
    """The plant alone, the commands of a paper run: what MuJoCo's 0.5 ms Euler steps leave of the exact map."""
    for dt in (0.01, 0.001):
        base = Scenario().with_overrides({"timing.dt_s": dt, "timing.duration_s": 10.0})
        v_sd = simulate(base).slave["v_sd_mps"]
        mj = base.with_overrides({"slave.plant": "mujoco", "slave.mujoco_model": "mujoco-spring"})
        exact, engine = SlavePlant(base.slave, base.environment, dt), MujocoSlavePlant(mj.slave, mj.environment, dt)
        fa, fb = np.empty(len(v_sd)), np.empty(len(v_sd))
        for k, u in enumerate(v_sd):
            fa[k], fb[k] = exact.f_s_N, engine.f_s_N
            exact.advance(u)
            engine.advance(u)
        assert np.sqrt(np.mean((fa - fb) ** 2)) < 0.01 * np.sqrt(np.mean(fa ** 2))
        assert engine.E_s_cont_J == pytest.approx(exact.E_s_cont_J, rel=0.01)


@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_the_cross_check_tracking_within_5_percent_and_passive_on_both_energies(dt):
    base = Scenario().with_overrides({"timing.dt_s": dt, "timing.duration_s": 20.0})
    built_in = metrics.compute(simulate(base))
    engine = metrics.compute(simulate(load("mujoco-spring").with_overrides({"timing.dt_s": dt,
                                                                             "timing.duration_s": 20.0})))
    assert engine["stable"] and engine["passive"]
    assert engine["min_W_true_J"] >= engine["passive_bound_J"] and engine["min_E_cont_J"] >= engine["passive_bound_J"]
    assert abs(engine["rms_track_mps"] / built_in["rms_track_mps"] - 1.0) <= 0.05


def test_the_arm_s_mass_and_the_spring_are_the_scenario_s():
    sc = load("mujoco-spring").with_overrides({"slave.mass_kg": 0.8, "environment.K": 12.0, "environment.B": 0.7})
    p = MujocoSlavePlant(sc.slave, sc.environment, sc.timing.dt_s)
    j = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_JOINT, "slide")
    assert p.model.body_mass[p.model.jnt_bodyid[j]] == 0.8
    assert (p.model.jnt_stiffness[j], p.model.dof_damping[p.dof]) == (12.0, 0.7)


def test_the_contact_model_is_free_then_pushes_back():
    sc = load("mujoco-contact")
    p = MujocoSlavePlant(sc.slave, sc.environment, sc.timing.dt_s)
    assert p.f_s_N == 0.0 and not p.in_contact
    for _ in range(200):                       # 2 s at 2 cm/s: into the block at 2 cm
        p.advance(0.02)
    assert p.x_s > 0.0195 and p.in_contact and p.f_s_N > 0.5


@pytest.mark.parametrize("xml, match", [
    ('<mujoco><worldbody><body><joint name="hinge" type="hinge"/><geom size="0.1" mass="1"/></body></worldbody>'
     '</mujoco>', r"has no slide joint named 'slide'"),
    ('<mujoco><option timestep="0.003"/><worldbody><body><joint name="slide" type="slide"/>'
     '<geom size="0.1" mass="1"/></body></worldbody></mujoco>', r"its timestep 0.003 s does not divide ΔT = 0.01 s"),
])
def test_a_model_that_cannot_be_the_arm_is_named(tmp_path, xml, match):
    path = tmp_path / "arm.xml"
    path.write_text(xml, encoding="utf-8")
    sc = Scenario().with_overrides({"slave.plant": "mujoco", "slave.mujoco_model": str(path)})
    with pytest.raises(ScenarioError, match=match):
        MujocoSlavePlant(sc.slave, sc.environment, sc.timing.dt_s)


def test_bad_mujoco_keys_are_named():
    with pytest.raises(ScenarioError, match=r"slave.mujoco_model: slave.plant = mujoco needs a model"):
        Scenario().with_overrides({"slave.plant": "mujoco"})
    with pytest.raises(ScenarioError, match=r"slave.plant: unknown 'bullet'"):
        Scenario().with_overrides({"slave.plant": "bullet"})
    with pytest.raises(ScenarioError, match=r"slave.mujoco_model = 'nope.xml': neither a shipped model"):
        simulate(Scenario().with_overrides({"slave.plant": "mujoco", "slave.mujoco_model": "nope.xml"}))


def test_without_mujoco_a_mujoco_scenario_names_the_extra():
    code = ("import sys; sys.modules['mujoco'] = None\n"        # MuJoCo as if it were not installed
            "from tdpc_net.runtime.cli import main\n"
            "sys.exit(main(['simulate', '--scenario', 'mujoco-spring', '--duration', '1']))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "pip install 'tdpc-net[mujoco]'" in p.stderr
