"""The slave arm as a MuJoCo model (tdpc_net.mujoco_plant) against the built-in exact map it stands in for."""

from __future__ import annotations

import math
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


def test_through_the_wrist_f_s_is_the_sensor_s_force_and_the_tip_meets_the_block_at_2_cm():
    sc = load("mujoco-wrist")
    p = MujocoSlavePlant(sc.slave, sc.environment, sc.timing.dt_s)
    wrist = p.model.jnt_dofadr[p.model.joint("wrist").id]
    for _ in range(200):                       # 2 s at 2 cm/s: the tip into the block at 2 cm
        p.advance(0.02)
    assert p.x_s > 0.0195 and p.in_contact and p.f_s_N > 0.5
    assert p.f_s_N == p.data.qfrc_passive[wrist]                  # the spring's force, the sensor's reading
    stiffness, deflection = p.model.jnt_stiffness[p.model.joint("wrist").id], p.data.qpos[wrist]
    assert p.f_s_N == pytest.approx(-stiffness * deflection, rel=0.02)   # pressed: the sensor compressed


def paper_profile_run(name: str, dt: float, **overrides) -> dict:
    from tdpc_net import profiles
    from tdpc_net.simulator import with_profile_delays

    prof = profiles.load("paper")
    sc = with_profile_delays(load(name).with_overrides({"timing.dt_s": dt, **overrides}), prof)
    return metrics.compute(simulate(sc, profile=prof))


@pytest.mark.parametrize("name", ["mujoco-contact", "mujoco-wrist"])
def test_without_the_plant_rate_guard_mujoco_s_contact_is_not_passive_on_the_physical_energy(name):
    """docs/scenarios.md, "MuJoCo at the slave": the constraint force on a rigid arm answers the arm's actuator
    force within the step, so no sampled rule sees the energy of a tick in which a press begins; through the
    wrist the sensor rings within a 10 ms tick.  20 s, the paper profile, the TDPN guard at the slave's ticks only."""
    dt = 0.001 if name == "mujoco-contact" else 0.01
    m = paper_profile_run(name, dt, **{"controller.plant_rate_guard": False})
    assert m["stable"] and m["min_W_true_J"] >= m["passive_bound_J"]             # passive on the samples ...
    assert m["min_E_cont_J"] < 10 * m["passive_bound_J"]                          # ... tens of mJ generated


@pytest.mark.parametrize("controller", ["ptdpc-anchored", "tdpn"])
@pytest.mark.parametrize("name, dt", [("mujoco-contact", 0.001), ("mujoco-contact", 0.01), ("mujoco-wrist", 0.001)])
def test_with_the_guard_at_mujoco_s_steps_the_contact_is_stable_and_passive_on_both_energies(name, dt, controller):
    m = paper_profile_run(name, dt, **{"controller.name": controller})
    assert m["stable"] and m["passive"] and m["contact_fraction"] > 0.0
    assert m["min_W_true_J"] >= m["passive_bound_J"] and m["min_E_cont_J"] >= m["passive_bound_J"]


def test_the_guard_keeps_every_tick_s_output_within_the_allowance_and_without_one_is_the_plain_step():
    sc = load("mujoco-contact")
    free, same, held = (MujocoSlavePlant(sc.slave, sc.environment, 0.001) for _ in range(3))
    for k in range(600):                                  # into the block and pressing: 0.6 s at 5 cm/s
        free.advance(0.05)
        same.advance(0.05, allowance_J=math.inf)
        held.advance(0.05, allowance_J=1e-3)
        assert held.E_out_J <= 1e-3 + 1e-15
    assert free.E_out_J > 5e-3 and held.n_cut_steps > 0 and same.n_cut_steps == 0
    assert (same.x_s, same.v_s, same.E_s_cont_J) == pytest.approx((free.x_s, free.v_s, free.E_s_cont_J), abs=1e-12)
    assert held.x_s < free.x_s                            # it pressed less


@pytest.mark.parametrize("guarded", [False, True])
def test_a_model_that_diverges_stays_diverged_and_says_so_in_the_log_not_in_a_file(guarded, tmp_path, monkeypatch,
                                                                                   caplog):
    """A velocity loop far too stiff for MuJoCo's 0.5 ms Euler steps: the run reads unstable, MuJoCo's automatic
    reset does not put the arm back at rest, and the divergence is said in the log (MuJoCo's own warnings too),
    not in a MUJOCO_LOG.TXT in the cwd."""
    monkeypatch.chdir(tmp_path)
    sc = load("mujoco-contact" if guarded else "mujoco-spring").with_overrides(
        {"slave.Kp": 1e5, "timing.duration_s": 1.0})
    with caplog.at_level("WARNING", logger="tdpc_net.mujoco_plant"):
        result = simulate(sc)
    m = metrics.compute(result)
    assert not m["stable"] and not np.isfinite(result.slave["v_s_mps"][-1])
    assert f"MuJoCo model {sc.slave.mujoco_model}.xml diverged at t = " in caplog.text
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize("xml, match", [
    ('<mujoco><worldbody><body><joint name="hinge" type="hinge"/><geom size="0.1" mass="1"/></body></worldbody>'
     '</mujoco>', r"has no slide joint named 'slide'"),
    ('<mujoco><option timestep="0.003"/><worldbody><body><joint name="slide" type="slide"/>'
     '<geom size="0.1" mass="1"/></body></worldbody></mujoco>', r"its timestep 0.003 s does not divide ΔT = 0.01 s"),
    ('<mujoco><worldbody><body><joint name="slide" type="slide"/><geom size="0.1" mass="1"/></body>'
     '<body><joint name="wrist" type="slide"/><geom size="0.1" mass="1"/></body></worldbody></mujoco>',
     r"joint 'wrist' must be a slide joint along the arm's axis in a body below the arm's"),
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


def test_an_offline_mujoco_recording_names_the_model_and_has_its_contacts_on_the_timeline(tmp_path):
    from tdpc_net.analysis.offline_run import save_result
    from tdpc_net.io.readback import read

    sc = load("mujoco-contact").with_overrides({"timing.duration_s": 4.0})
    result = simulate(sc)
    save_result(result, tmp_path / "c.rrd", recording_id="mujoco-contact", summary=metrics.compute(result),
                scenario_name="mujoco-contact")
    rec = read(tmp_path / "c.rrd")
    run = rec.properties["run"]
    assert (run["slave_plant"], run["slave_robot"], run["mujoco_model"]) == ("mujoco", "model", "mujoco-contact.xml")
    changes = [e for e in rec.events if e["text"].startswith("slave: contact")]
    contact = result.slave["contact"].astype(int)
    made = np.flatnonzero(np.diff(contact) == 1) + 1
    assert changes and [e["text"] for e in changes if " made " in e["text"]] == \
        [f"slave: contact made at tick {m}" for m in made]
    assert all(e["time_ns"] == int(e["text"].rsplit(" ", 1)[1]) * sc.dt_ns for e in changes)
