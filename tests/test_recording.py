"""The Rerun recording layout, written by the real SDK and read back with Rerun's own reader."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tdpc_net.controllers import registry
from tdpc_net import metrics, profiles

from tdpc_net.analysis import offline_run
from tdpc_net.io import entities, readback, rerun_writer
from tdpc_net.analysis import verdict

from tdpc_net.analysis import report
from tdpc_net.master import MASTER_FIELDS
from tdpc_net.scenario import Scenario
from tdpc_net.simulator import simulate
from tdpc_net.slave import SLAVE_FIELDS

RERUN = str(Path(sys.executable).parent / "rerun")


def verify(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def offline(tmp_path_factory):
    """A 3 s lossy offline run, saved and read back."""
    sc = Scenario().with_overrides({"timing.duration_s": 3.0})
    result = simulate(sc, profile=profiles.load("lossy"))
    path = tmp_path_factory.mktemp("rec") / "lossy.rrd"
    summary = metrics.compute(result)
    offline_run.save_result(result, path, recording_id="test-offline", summary=summary)
    return result, path, readback.read(path), summary


def test_every_record_field_is_logged_exactly_once():
    for role, fields in (("master", MASTER_FIELDS), ("slave", SLAVE_FIELDS)):
        logged = [f for g in entities.GROUPS[role] for f in g.fields] + [entities.TICK_FIELD[role]]
        assert sorted(logged) == sorted(fields)
        paths = [g.path for g in entities.GROUPS[role]]
        assert len(set(paths)) == len(paths) and all(p.startswith(f"/{role}/") for p in paths)


def test_an_offline_run_reads_back_bit_for_bit(offline):
    result, path, rec, _ = offline
    assert rec.recording_id == "test-offline"
    for role in ("master", "slave"):
        back = rec.columns(role)
        ours = getattr(result, role)
        assert back.keys() == ours.keys()
        for name, col in ours.items():
            assert back[name].dtype == col.dtype, name
            np.testing.assert_array_equal(back[name], col, err_msg=f"{role}.{name}")


def test_entity_paths_and_row_counts_match_the_ticks(offline):
    result, _, rec, _ = offline
    n = result.scenario.n_ticks
    expected = {g.path for gs in entities.GROUPS.values() for g in gs}
    expected |= {"/run/energy/W_true", "/run/energy/continuous_net", "/run/environment/position",
                 "/run/estimator/theta_true", "/run/estimator/theta_error"}
    assert set(rec.series) == expected
    for gs in entities.GROUPS.values():
        for g in gs:
            s = rec.series[g.path]
            assert len(s["@tick"]) == n and list(s["@tick"]) == list(range(n))
            np.testing.assert_array_equal(s["@time_ns"], s["@tick"] * result.scenario.dt_ns)
    slots, W_true = metrics.network_energy(result)
    np.testing.assert_array_equal(rec.series["/run/energy/W_true"]["W_true_J"], W_true)
    np.testing.assert_array_equal(rec.series["/run/energy/W_true"]["@slot"], slots)
    # Fig. 6 f compares packet by packet: the slave's slot timeline is m − D
    S = rec.series["/slave/force"]
    np.testing.assert_array_equal(S["@slot"], S["@tick"] - result.playout_ticks)


def test_the_file_passes_rerun_verify_and_carries_the_blueprint(offline):
    import rerun.chunk as rc

    _, path, _, _ = offline
    p = verify(path)
    assert p.returncode == 0, p.stderr
    assert [b.kind for b in rc.RrdReader(path).blueprints()] == ["blueprint"]


def test_report_of_an_offline_recording_is_the_runs_metrics(offline):
    _, _, rec, summary = offline
    again = report.summarize(rec)
    assert again.pop("recording_id") == "test-offline"
    assert again == summary


def test_tick_table_queues_blocks_and_the_rest_at_flush(tmp_path):
    stream = rerun_writer.open_stream("test-blocks", save=tmp_path / "b.rrd")
    rec = rerun_writer.RerunRecorder(stream)
    table = rerun_writer.TickTable(rec, "slave", 1_000_000, 100, t0_ns=1_700_000_000_000_000_000)
    sc = Scenario()
    from tdpc_net.slave import SlaveCore
    core = SlaveCore(sc, 3, control=registry.slave(sc))
    for m in range(250):
        core.measure(m)
        table.append(core.actuate(m, []))
        table.poll()
    groups = len(entities.SLAVE_GROUPS)
    assert len(rec.pending) == 2 * groups and table.held == 50   # two full blocks, the rest held
    table.flush()
    assert len(rec.pending) == 3 * groups
    assert rec.pump() and len(rec.pending) == 3 * groups - 1
    rec.drain()
    assert not rec.pump() and rec.n_rows == 250 * groups
    stream.flush()
    stream.disconnect()
    back = readback.read(tmp_path / "b.rrd")
    s = back.series["/slave/playout/slot"]
    assert list(s["@tick"]) == list(range(250))
    np.testing.assert_array_equal(s["@wall_ns"], 1_700_000_000_000_000_000 + s["@tick"] * 1_000_000)
    np.testing.assert_array_equal(s["n"], np.arange(250) - 3)


def test_a_killed_writer_keeps_what_it_flushed_and_rerun_recovers_the_file(tmp_path):
    path = tmp_path / "killed.rrd"
    code = textwrap.dedent(f"""
        import os, signal, sys
        from tdpc_net.controllers import registry
        from tdpc_net.io import rerun_writer
        from tdpc_net.scenario import Scenario
        from tdpc_net.slave import SlaveCore
        stream = rerun_writer.open_stream("test-killed", save={str(path)!r})
        rec = rerun_writer.RerunRecorder(stream)
        table = rerun_writer.TickTable(rec, "slave", 10_000_000, 10)
        sc = Scenario()
        core = SlaveCore(sc, 2, control=registry.slave(sc))
        for m in range(55):
            core.measure(m)
            table.append(core.actuate(m, []))
            table.poll()
        rec.drain()
        stream.flush()
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == -9, p.stderr
    assert verify(path).returncode != 0                       # no footer: not a closed file
    back = readback.read(path)                                # but every flushed block is there
    assert list(back.series["/slave/velocity"]["@tick"]) == list(range(50))
    fixed = tmp_path / "fixed.rrd"
    m = subprocess.run([RERUN, "rrd", "merge", "--continue-on-error", str(path), "-o", str(fixed)],
                       capture_output=True, text=True, timeout=60)
    assert m.returncode == 0 and verify(fixed).returncode == 0


def test_bad_files_are_clear_errors(tmp_path, offline):
    _, path, _, _ = offline
    junk = tmp_path / "junk.rrd"
    junk.write_text("not a recording")
    with pytest.raises(ValueError, match=r"junk\.rrd: not a readable Rerun recording"):
        readback.read(junk)
    with pytest.raises(FileNotFoundError, match=r"nothing\.rrd: no such recording"):
        readback.read(tmp_path / "nothing.rrd")
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(path.read_bytes()[:3000])
    with pytest.raises(ValueError, match=r"cut\.rrd: not a readable Rerun recording"):
        readback.read(cut)
    bare = readback.Recorded({}, {})
    with pytest.raises(ValueError, match=r"x\.rrd: no /run/info document"):
        report.summarize(bare, source="x.rrd")
    with pytest.raises(ValueError, match=r"recording has no /master/velocity"):
        bare.columns("master")


def test_theta_true_is_recorded_per_tick_and_its_error_ends_at_the_summary_s(offline):
    from tdpc_net.identification import true_theta
    result, _, rec, summary = offline
    sc = result.scenario
    true = rec.series["/run/estimator/theta_true"]
    expected = true_theta(mass_kg=sc.slave.mass_kg, Kp=sc.slave.Kp, Ki=sc.slave.Ki, K=sc.environment.K,
                          B=sc.environment.B, dt_s=sc.timing.dt_s)
    for name, value in zip(entities.THETA_TRUE_FIELDS, expected):
        assert np.all(true[name] == value), name
    err = rec.series["/run/estimator/theta_error"]["theta_rel_error"]
    assert len(err) == sc.n_ticks and err[-1] == pytest.approx(summary["theta_rel_error"], rel=1e-12)


def test_a_recording_made_before_the_environment_entities_reads_as_a_perfect_sensor_in_contact(offline):
    _, _, rec, _ = offline
    older = readback.Recorded({p: s for p, s in rec.series.items()
                                if p not in entities.FILLED}, rec.documents, rec.recording_id)
    cols = older.columns("slave")
    np.testing.assert_array_equal(cols["f_s_true_N"], cols["f_s_N"])
    np.testing.assert_array_equal(cols["v_s_meas_mps"], cols["v_s_mps"])
    assert np.all(cols["contact"] == 1) and np.all(np.isnan(cols["K_env_Npm"]))


def test_the_blueprint_has_an_environment_tab_showing_every_environment_entity(offline):
    _, _, rec, _ = offline
    tabs = {t.name: t for t in rerun_writer.blueprint().root_container.contents}
    assert list(tabs)[:4] == ["Fig. 6", "network", "controller", "environment"]
    shown = {path for view in tabs["environment"].contents for path in view.contents}
    env = {p for p in rec.series if p.startswith(("/slave/environment/", "/run/environment/", "/run/estimator/"))}
    assert len(env) == 6 and env <= shown
    assert {"/slave/force", "/slave/sensor/velocity"} <= shown      # what the slave measures, beside the truth
    # nothing shown that is not recorded (a robot process's states: real-time runs with one only)
    assert shown - {entities.ROBOT_STATE} <= set(rec.series)


def test_an_offline_recording_is_named_and_carries_its_run_properties_and_summary(offline):
    result, _, rec, summary = offline
    assert rec.name == "lossy · ptdpc-anchored · 10 ms"
    assert rec.properties["run"]["profile"] == "lossy" and rec.properties["run"]["duration_s"] == 3.0


def test_events_are_the_launcher_s_the_safe_states_and_the_verdict_s_failures():
    from tdpc_net.analysis.run_summary import RunSummary
    from tdpc_net.master import MASTER_FIELDS
    from tdpc_net.slave import SLAVE_FIELDS
    sc = Scenario().with_overrides({"timing.duration_s": 0.1})
    M = {k: np.zeros(10) for k in MASTER_FIELDS}
    S = {k: np.zeros(10) for k in SLAVE_FIELDS}
    M["n"], S["m"] = np.arange(10), np.arange(10)
    M["safe"] = np.array([0, 0, 1, 1, 1, 0, 0, 0, 0, 0], bool)
    S["safe"] = np.array([0, 0, 0, 1, 1, 1, 1, 1, 1, 1], bool)          # never left
    t0 = 1_000_000_000_000
    built = readback.RecordedBuilder()
    summary = {"stable": True, "passive": False, "passive_W_true": True, "passive_E_cont": False,
               "network_directions": {"fwd": {"accounted": True}}}
    both = RunSummary(sc, playout_ticks=0, out=built, t0_ns=t0, relay=False)    # the safe states
    for role, cols in (("master", M), ("slave", S)):
        table = np.column_stack([np.asarray(cols[f], dtype=np.float64) for f in entities.FIELDS[role]])
        rerun_writer.TickTable(both, role, sc.dt_ns, 4).queue_table(table)
    both.finish()
    rerun_writer.queue_run_events(built, verdict.verdict_text(summary), end_ns=sc.n_ticks * sc.dt_ns, t0_ns=t0,
                                  launcher_events=[(t0 - 5, "started all three"), (t0 + 42_000_000, "fault: slave lost")])
    ev = [(e["time_ns"], e["wall_ns"], e["level"], e["text"]) for e in built.build().events]
    assert ev == [
        (0, t0 - 5, "INFO", "started all three"),                         # before the grid: at its start
        (20_000_000, t0 + 20_000_000, "WARN", "master: safe state entered at tick 2"),
        (30_000_000, t0 + 30_000_000, "WARN", "slave: safe state entered at tick 3"),
        (42_000_000, t0 + 42_000_000, "WARN", "fault: slave lost"),
        (50_000_000, t0 + 50_000_000, "INFO", "master: safe state left at tick 5"),
        (100_000_000, t0 + 100_000_000, "ERROR", "verdict: not passive (E_cont below the bound)"),
    ]
    assert verdict.verdict_text(summary) == "not passive (E_cont below the bound)"
    assert verdict.verdict_text({"error": "no report from slave"}) == "error: no report from slave"
