"""The shipped research scenarios: they load, they are what their files say, and they show what they are for.

The figures of docs/scenarios.md come from `tdpc-net compare --scenario …`; these
tests assert the behaviour each scenario exists to show, offline.
"""

import json

import numpy as np
import pytest

from tdpc_net import scenario as sc
from tdpc_net.metrics import compute
from tdpc_net.scenario import Scenario, ScenarioError
from tdpc_net.simulator import simulate

SHIPPED = ("identification", "mujoco-contact", "mujoco-spring", "mujoco-wrist", "noisy-sensor", "paper",
           "stiffness-step", "wall-contact")


def metrics_of(name: str, **overrides):
    return compute(simulate(sc.load(name).with_overrides(overrides)))


def test_the_shipped_scenarios_are_listed_and_each_has_a_line():
    assert sc.shipped() == list(SHIPPED)
    for name in SHIPPED:
        assert sc.description(name) and sc.load(name) == sc.load(sc.scenario_path(name))


def test_each_scenario_is_the_paper_s_but_for_what_it_sets():
    paper = sc.to_dict(Scenario())
    changed = {name: {f"{s}.{k}" for s, keys in sc.to_dict(sc.load(name)).items() for k, v in keys.items()
                      if paper[s][k] != v} for name in SHIPPED}
    assert changed == {
        "paper": set(),
        "wall-contact": {"environment.model", "environment.wall_x_m", "environment.K", "environment.B"},
        "noisy-sensor": {"sensor.force_noise_std_N", "sensor.position_quantum_m", "sensor.seed", "estimator.R2"},
        "identification": {"operator.excitation", "operator.frequencies_hz", "operator.amplitudes_mps",
                           "estimator.P0", "timing.duration_s"},
        "stiffness-step": {"environment.K_steps", "timing.duration_s"},
        "mujoco-spring": {"slave.plant", "slave.mujoco_model"},
        "mujoco-contact": {"slave.plant", "slave.mujoco_model", "environment.model", "environment.wall_x_m",
                           "environment.K", "environment.B", "controller.plant_rate_guard"},
        "mujoco-wrist": {"slave.plant", "slave.mujoco_model", "environment.model", "environment.wall_x_m",
                         "environment.K", "environment.B", "controller.plant_rate_guard"},
    }


def test_a_scenario_s_trajectory_file_is_relative_to_the_scenario_file(tmp_path):
    (tmp_path / "moves").mkdir()
    csv = sc.scenario_path("paper").parent / "trajectory-example.csv"
    (tmp_path / "moves" / "reach.csv").write_text(csv.read_text(encoding="utf-8"), encoding="utf-8")
    f = tmp_path / "reach.toml"
    f.write_text('[operator]\nexcitation = "trajectory"\ntrajectory_csv = "moves/reach.csv"\n')
    s = sc.load(f)
    assert s.operator.trajectory_csv == str((tmp_path / "moves" / "reach.csv").resolve())
    assert s.excitation.peak_mps == pytest.approx(0.187, abs=0.01)
    m = compute(simulate(s.with_overrides({"timing.duration_s": 4.0})))
    assert m["stable"] and m["peak_v_m_mps"] > 0.05


def test_a_missing_trajectory_is_named_before_anything_runs(tmp_path):
    s = Scenario().with_overrides({"operator.excitation": "trajectory",
                                   "operator.trajectory_csv": str(tmp_path / "gone.csv")})
    with pytest.raises(ScenarioError, match=r"gone\.csv"):
        s.excitation


def test_identification_at_10_ms_finds_the_model_and_the_paper_s_sine_does_not():
    ident = metrics_of("identification")
    assert ident["theta_rel_error"] <= 0.02 and ident["stable"] and ident["passive"]
    paper = metrics_of("paper")
    assert paper["theta_rel_error"] > 0.5                     # the response at 2 Hz, not the model


def test_the_wall_bounces_without_a_controller_and_a_slave_side_observer_keeps_it_stable():
    none = metrics_of("wall-contact", **{"controller.name": "none"})
    assert not none["stable"] and none["contact_onsets"] >= 10       # bounces, and grows
    anchored = metrics_of("wall-contact")
    assert anchored["stable"] and anchored["passive_W_true"] and anchored["contact_onsets"] >= 1
    # contact begins within a tick, where the held command's energy is not yet known to the guards:
    # physically active at 10 ms, by a few mJ (docs/scenarios.md)
    assert -0.01 < anchored["min_E_cont_J"] < anchored["passive_bound_J"]
    tdpn = metrics_of("wall-contact", **{"controller.name": "tdpn"})
    assert tdpn["stable"] and tdpn["contact_onsets"] >= 1             # stable, not passive at 10 ms (docs)
    # the Table I controllers correct the slave from the master, a forward delay late: the wall grows
    assert not metrics_of("wall-contact", **{"controller.name": "ptdpc-deriv"})["stable"]


def test_noise_reaches_what_the_slave_measures_and_not_the_physics():
    r = simulate(sc.load("noisy-sensor").with_overrides({"timing.duration_s": 3.0}))
    S = r.slave
    noise = S["f_s_N"] - S["f_s_true_N"]
    assert 0.004 < np.std(noise) < 0.006                      # 5 mN
    q = sc.load("noisy-sensor").sensor.position_quantum_m
    assert np.allclose(S["x_s_meas_m"] / q, np.round(S["x_s_meas_m"] / q), atol=1e-6)
    assert np.max(np.abs(S["x_s_meas_m"] - S["x_s_m"])) <= q / 2 + 1e-15
    # the differenced encoder velocity: the count changes over ΔT
    np.testing.assert_allclose(S["v_s_meas_mps"][1:], np.diff(S["x_s_meas_m"]) / 0.01, atol=1e-12)


@pytest.mark.parametrize("controller", ["ptdpc-anchored", "tdpn", "wave"])
def test_noise_leaves_the_controllers_passive_on_the_paper_scenario_stable(controller):
    assert metrics_of("paper", **{"controller.name": controller})["passive"]
    m = metrics_of("noisy-sensor", **{"controller.name": controller})
    assert m["stable"] and m["passive"]


def test_a_stiffness_step_is_applied_and_the_estimator_is_judged_against_the_model_in_force():
    r = simulate(sc.load("stiffness-step"))
    K = r.slave["K_env_Npm"]
    t = r.slave["m"] * r.scenario.timing.dt_s
    assert set(K[t < 10.0 - 1e-9]) == {5.0} and set(K[t >= 10.0 - 1e-9]) == {50.0}
    f, x, v = r.slave["f_s_true_N"], r.slave["x_s_m"], r.slave["v_s_mps"]
    np.testing.assert_array_equal(f, K * x + 0.5 * v)              # the force steps with K
    m = compute(r)
    assert m["stable"] and m["passive"] and m["theta_rel_error"] is not None


def test_the_scenarios_command_lists_every_shipped_scenario():
    from test_cli import tdpc
    p = tdpc("scenarios")
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert [line.split()[0] for line in lines] == list(SHIPPED)
    p = tdpc("simulate", "--scenario", "wall-contact", "--duration", "2", "--json")
    assert p.returncode == 0, p.stderr
    m = json.loads(p.stdout)
    assert m["contact_fraction"] < 1.0 and m["theta_rel_error"] is None


def test_a_trajectory_run_s_recording_reports_without_its_trajectory_file(tmp_path):
    from tdpc_net.analysis import report
    from tdpc_net.io import readback
    from tdpc_net.runtime.offline import run_timed
    csv = tmp_path / "reach.csv"
    csv.write_text((sc.scenario_path("paper").parent / "trajectory-example.csv").read_text(encoding="utf-8"),
                   encoding="utf-8")
    s = Scenario().with_overrides({"operator.excitation": "trajectory", "operator.trajectory_csv": str(csv),
                                   "timing.duration_s": 3.0})
    m = run_timed(s, save=tmp_path / "reach.rrd")
    csv.unlink()                                   # the recording travels; its trajectory file does not
    again = report.summarize(readback.read(tmp_path / "reach.rrd"))
    for key in ("stable", "stable_v_bound_mps", "min_W_true_J", "rms_track_mps", "drift_m"):
        assert again[key] == m[key], key
