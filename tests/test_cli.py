"""The ``tdpc-net`` command as users run it: a real subprocess, stdout vs stderr."""

import json
import re
import os
import shutil
import subprocess
import sys

import pytest
from tdpc_net.runtime.child import command

REQUIRED = {"controller", "dt_s", "tf_s", "tb_s", "duration_s", "stable", "min_W_J", "final_W_J",
            "min_W_true_J", "final_E_cont_J", "rms_track_mps", "rms_f_pred_N", "peak_f_pc_N",
            "peak_v_pc_mps", "pc_activations", "case_counts", "wall_s"}


def tdpc(*args, timeout=120):
    exe = shutil.which("tdpc-net", path=os.path.dirname(sys.executable))
    cmd = [exe] if exe else command()
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=timeout)


def test_simulate_json_is_exactly_one_object():
    p = tdpc("simulate", "--controller", "ptdpc", "--tf", "0.2", "--tb", "0.3", "--dt", "0.01",
             "--duration", "5", "--set", "slave.Kp=40", "--json")
    assert p.returncode == 0, p.stderr
    m = json.loads(p.stdout)            # the whole of stdout is one JSON document
    assert isinstance(m, dict) and REQUIRED <= m.keys()
    assert (m["controller"], m["dt_s"], m["tf_s"], m["tb_s"], m["duration_s"]) == ("ptdpc", 0.01, 0.2, 0.3, 5.0)
    assert set("123456") <= m["case_counts"].keys()
    assert {"clipped_negative_alpha", "unmatched_negative_W"} <= m["case_counts"].keys()
    assert isinstance(m["stable"], bool) and m["wall_s"] > 0
    assert "simulating" in p.stderr


def test_simulate_summary_and_scenario_file(tmp_path):
    f = tmp_path / "stiff.toml"
    f.write_text('[environment]\nK = 20.0\n[controller]\nname = "tdpa"\n')
    p = tdpc("simulate", "--scenario", str(f), "--duration", "2")
    assert p.returncode == 0, p.stderr
    assert "controller      tdpa" in p.stdout and "Table I" in p.stdout


@pytest.mark.parametrize("args, message", [
    (["--set", "slave.Kq=1"], "unknown key 'slave.Kq'"),
    (["--set", "slave.mass_kg=-1"], "slave.mass_kg: must be > 0, got -1"),
    (["--set", "environment.K=nan"], "environment.K: NaN is not allowed"),
    (["--set", "novalue"], "expected section.key=value"),
    (["--scenario", "/nonexistent/x.toml"], "unknown scenario '/nonexistent/x.toml': not a shipped scenario"),
    (["--scenario", "wall-contact", "--set", "environment.model=glass"],
     "environment.model: unknown 'glass'; choose one of spring-damper, wall, hunt-crossley"),
    (["--set", "operator.excitation=trajectory", "--set", "operator.trajectory_csv=/nonexistent/t.csv"],
     "/nonexistent/t.csv"),
    (["--set", "environment.K_steps=[[5.0, 50.0], [4.0, 5.0]]"], "environment.K_steps: the times must increase"),
])
def test_bad_input_is_a_clear_error(args, message):
    p = tdpc("simulate", "--json", *args)
    assert p.returncode == 2
    assert p.stdout == ""
    assert message in p.stderr


def verify(*paths):
    rerun = os.path.join(os.path.dirname(sys.executable), "rerun")
    return subprocess.run([rerun, "rrd", "verify", *map(str, paths)], capture_output=True, text=True, timeout=120)


def test_paper_prints_one_table_and_saves_every_run(tmp_path):
    p = tdpc("paper", "--markdown", "--save-dir", str(tmp_path / "runs"), timeout=600)
    assert p.returncode == 0, p.stderr
    lines = [line for line in p.stdout.splitlines() if line.startswith("|")]
    assert len(lines) == 2 + 18        # header, rule, 9 experiments at each ΔT
    assert sum("Fig. 6" in line for line in lines) == 4
    assert "NO" in p.stdout             # Fig. 4 is unstable
    files = sorted((tmp_path / "runs").glob("*.rrd"))
    assert len(files) == 18
    if verify(*files).returncode != 0:                  # all in one rerun process; if one fails, which
        assert [f.name for f in files if verify(f).returncode != 0] == []
    r = tdpc("report", str(tmp_path / "runs" / "fig6-ptdpc-deriv-tf200-tb300-dt10ms.rrd"), "--json")
    m = json.loads(r.stdout)
    assert (m["controller"], m["dt_s"], m["tf_s"], m["tb_s"]) == ("ptdpc-deriv", 0.01, 0.2, 0.3)


def test_paper_with_no_process_to_run_on_is_a_clear_error():
    p = tdpc("paper", "--jobs", "0")
    assert p.returncode == 2 and "paper: --jobs 0: need at least 1 process" in p.stderr


def test_simulate_save_then_report_gives_the_same_metrics(tmp_path):
    rrd = tmp_path / "sim.rrd"
    p = tdpc("simulate", "--profile", "lossy", "--duration", "4", "--json", "--save", str(rrd))
    assert p.returncode == 0, p.stderr
    m = json.loads(p.stdout)
    assert m["recording"] == str(rrd) and verify(rrd).returncode == 0
    r = tdpc("report", str(rrd), "--json")
    assert r.returncode == 0, r.stderr
    again = json.loads(r.stdout)
    for key in ("wall_s", "real_time_factor", "recording"):     # of the run, not of the data
        m.pop(key)
    assert again == m
    text = tdpc("report", str(rrd))
    assert text.returncode == 0 and "controller      ptdpc-anchored" in text.stdout


def test_report_of_a_file_that_is_not_a_recording_is_a_clear_error(tmp_path):
    junk = tmp_path / "junk.rrd"
    junk.write_text("hello")
    p = tdpc("report", str(junk))
    assert p.returncode == 2 and "junk.rrd: not a readable Rerun recording" in p.stderr
    p = tdpc("report", str(tmp_path / "missing.rrd"))
    assert p.returncode == 2 and "missing.rrd: no such recording" in p.stderr


def test_bench_reports_the_figures():
    from tdpc_net.io import entities
    p = tdpc("bench", "--repeats", "1", "--duration", "2")
    assert p.returncode == 0, p.stderr
    b = json.loads(p.stdout)
    step = b["master_step"]
    # every step of the run after the horizon filled is timed: 2 s at 10 ms and at 1 ms
    assert (step["k50"]["k"], step["k50"]["steps"]) == (50, 200 - 50)
    assert (step["k500"]["k"], step["k500"]["steps"]) == (500, 2000 - 500)
    for s in step.values():
        assert 0 < s["median_us"] <= s["p99_us"] <= s["max_us"]
    slave = b["slave_step"]
    assert set(slave) == {"paper_10ms", "paper_1ms", "wall-contact_10ms", "wall-contact_1ms"}
    assert slave["paper_1ms"]["steps"] == 2000 and slave["wall-contact_10ms"]["steps"] == 200
    for s in slave.values():
        assert 0 < s["median_us"] <= s["p99_us"] <= s["max_us"]
    # the wall's Runge–Kutta sub-steps (0.1 ms) cost more than the exact map, and ten times more at 10 ms
    assert slave["wall-contact_1ms"]["median_us"] > slave["paper_1ms"]["median_us"]
    assert slave["wall-contact_10ms"]["median_us"] > 3 * slave["wall-contact_1ms"]["median_us"]
    rtf = b["simulator_real_time_factor"]
    # ten times the ticks per simulated second: the 1 ms simulation is several times slower
    assert rtf["dt_1ms"]["median"] * 3 < rtf["dt_10ms"]["median"]
    rec = b["recording_cost"]
    for role in ("master", "slave"):
        r = rec[role]
        assert r["samples"] == 2000 and r["entities"] == len(entities.GROUPS[role])
        assert r["spool_bytes_per_sample"] >= 8 * len(entities.FIELDS[role])     # a float64 per field
        assert r["spool_write_us_per_sample"] > 0 and r["rrd_bytes_per_sample"] > 0
    assert 0 < rec["rerun_send_in_paced_loop_us"]["p50"] <= rec["rerun_send_in_paced_loop_us"]["p99"]
    t = b["targets"]
    assert b["meets_targets"] == (max(step["k50"]["median_us"], step["k500"]["median_us"])
                                  <= t["master_step_median_us_max"]
                                  and rtf["dt_10ms"]["median"] >= t["rtf_10ms_min"]
                                  and rtf["dt_1ms"]["median"] >= t["rtf_1ms_min"])


def test_profiles_lists_one_line_each_and_checks_a_file(tmp_path):
    from tdpc_net import profiles
    p = tdpc("profiles")
    assert p.returncode == 0
    lines = p.stdout.strip().splitlines()
    assert len(lines) == len(profiles.shipped()) and any(line.startswith("paper ") for line in lines)
    p = tdpc("profiles", "check", str(profiles.load("lossy").path))
    assert p.returncode == 0 and "lossy.toml: ok" in p.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text("[forward]\nloss_pct = 101\n[backward]\n")
    p = tdpc("profiles", "check", str(bad))
    assert p.returncode == 2 and "bad.toml: [forward]: loss_pct = 101: must be <= 100" in p.stderr


def test_simulate_with_a_profile():
    p = tdpc("simulate", "--profile", "lossy", "--duration", "5", "--json")
    assert p.returncode == 0, p.stderr
    m = json.loads(p.stdout)
    assert m["profile"] == "lossy" and m["network"]["fwd_dropped"] > 0
    assert (m["tf_s"], m["tb_s"], m["playout_ticks"]) == (0.2, 0.3, 21)


# -- the command line's promises --------------------------------------------------------------

def test_version():
    import tdpc_net
    p = tdpc("--version")
    assert p.returncode == 0 and p.stdout.strip() == f"tdpc-net {tdpc_net.__version__}"


def subcommands():
    from tdpc_net.runtime.cli import build_parser
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, __import__("argparse")._SubParsersAction))
    return sub.choices


@pytest.mark.parametrize("name", sorted(subcommands()))
def test_every_subcommand_describes_itself_and_shows_its_true_defaults(name):
    from tdpc_net.scenario import Scenario
    parser = subcommands()[name]
    text = " ".join(parser.format_help().split())             # argparse wraps; compare unwrapped
    description = parser.description.split("\n\n")
    assert len(description) == 2 and len(description[1].split()) >= 20, parser.description
    assert "-v, --verbose" in text and "-q, --quiet" in text
    for action in parser._actions:
        if not action.option_strings or action.nargs == 0 or action.default == []:   # flags, repeatables
            continue
        flag = action.option_strings[-1]
        if action.default is None:
            mirrored = re.search(r"the scenario's (\w+)\.(\w+), (\S+) in the paper scenario", action.help or "")
            if mirrored:                                        # the value it names is the paper scenario's
                section, key, value = mirrored.groups()
                assert str(getattr(getattr(Scenario(), section), key)) == value, flag
            continue
        shown = " ".join(map(str, action.default)) if isinstance(action.default, list) else str(action.default)
        assert f"(default: {shown})" in text or "default:" in (action.help or ""), (name, flag, shown)


@pytest.mark.parametrize("argv", [
    ["demo"], ["simulate"], ["compare"], ["soak"], ["start", "--session", "s"], ["paper"],
    ["master", "--session", "s"], ["slave", "--session", "s"],
])
def test_a_scenario_files_duration_and_dt_are_used_unless_a_flag_says_otherwise(tmp_path, argv):
    from tdpc_net.runtime.cli import build_parser, scenario_from_args
    f = tmp_path / "long.toml"
    f.write_text("[timing]\nduration_s = 60.0\ndt_s = 0.005\n")
    parse = build_parser().parse_args
    sc = scenario_from_args(parse([*argv, "--scenario", str(f)]))
    assert (sc.timing.duration_s, sc.timing.dt_s) == (60.0, 0.005)
    sc = scenario_from_args(parse([*argv, "--scenario", str(f), "--set", "timing.duration_s=7"]))
    assert sc.timing.duration_s == 7.0
    if "--duration" in subcommands()[argv[0]].format_help():
        sc = scenario_from_args(parse([*argv, "--scenario", str(f), "--set", "timing.duration_s=7",
                                       "--duration", "3"]))
        assert sc.timing.duration_s == 3.0                       # the flag is the last word
    assert scenario_from_args(parse(argv)).timing.duration_s == 20.0   # the paper scenario's


def test_simulate_runs_a_scenario_files_duration(tmp_path):
    f = tmp_path / "short.toml"
    f.write_text("[timing]\nduration_s = 3.0\n")
    p = tdpc("simulate", "--scenario", str(f), "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["duration_s"] == 3.0


def test_the_session_is_required_where_it_is_required():
    for name in ("master", "slave", "relay", "start"):
        p = tdpc(name)
        assert p.returncode == 2 and "the following arguments are required: --session" in p.stderr, name
        assert "--session SESSION" in tdpc(name, "--help").stdout


@pytest.mark.parametrize("argv, flag, path", [
    (["simulate", "--save", "/proc/x.rrd"], "--save", "/proc/x.rrd"),
    (["demo", "--save", "/proc/x.rrd"], "--save", "/proc/x.rrd"),
    (["demo", "--out", "/proc/tdpc-net-out"], "--out", "/proc/tdpc-net-out"),
    (["soak", "--report", "/proc/r/report.md", "--profile", "zero"], "--report", "/proc/r/report.md"),
    (["soak", "--out", "/proc/s", "--profile", "zero"], "--out", "/proc/s"),
    (["compare", "--out", "/proc/c"], "--out", "/proc/c"),
    (["compare", "--report", "/proc/c/x.md"], "--report", "/proc/c/x.md"),
    (["paper", "--save-dir", "/proc/runs"], "--save-dir", "/proc/runs"),
])
def test_an_unwritable_output_path_stops_the_command_before_it_runs(tmp_path, argv, flag, path):
    p = subprocess.run([*command(), *argv], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    assert p.stdout == "" and p.stderr.count("\n") == 1, p.stderr       # one line, no traceback
    assert p.stderr.startswith(f"tdpc-net: error: {flag} {path}: ")
    assert list(tmp_path.iterdir()) == []                               # nothing ran, nothing written


def test_a_file_where_a_folder_is_needed_is_named(tmp_path):
    (tmp_path / "taken").write_text("")
    p = tdpc("simulate", "--save", str(tmp_path / "taken" / "x.rrd"))
    assert p.returncode == 2
    assert p.stderr == f"tdpc-net: error: --save {tmp_path / 'taken' / 'x.rrd'}: {tmp_path / 'taken'} is a file, not a folder\n"


def test_missing_output_folders_are_created(tmp_path):
    rrd = tmp_path / "new" / "deeper" / "sim.rrd"
    p = tdpc("simulate", "--duration", "1", "--save", str(rrd))
    assert p.returncode == 0, p.stderr
    assert verify(rrd).returncode == 0


def test_json_writes_a_missing_number_as_null():
    p = tdpc("simulate", "--controller", "tdpn", "--duration", "2", "--json")
    assert p.returncode == 0, p.stderr

    def no_constants(name):
        raise AssertionError(f"{name} in the JSON output")
    m = json.loads(p.stdout, parse_constant=no_constants)
    assert m["rms_f_pred_N"] is None                   # tdpn predicts nothing
    assert m["rms_track_settled_mps"] is None          # 2 s is shorter than the 5 s start-up


def test_quiet_prints_only_results_and_verbose_more():
    p = tdpc("simulate", "--duration", "1", "-q")
    assert p.returncode == 0 and p.stderr == "" and "controller" in p.stdout
    p = tdpc("simulate", "--duration", "1")
    assert p.stderr.startswith("simulating ")
    p = tdpc("simulate", "--duration", "1", "--set", "nope", "-q")
    assert p.returncode == 2 and p.stderr.startswith("tdpc-net: error: --set 'nope'")


def test_the_process_scripts_of_a_checkout_run_the_commands():
    from pathlib import Path
    scripts = Path(__file__).resolve().parent.parent / "processes"
    for role in ("master", "slave", "relay", "demo"):
        p = subprocess.run([sys.executable, str(scripts / f"{role}.py"), "--help"], capture_output=True,
                           text=True, timeout=60)
        assert p.returncode == 0 and p.stdout.startswith(f"usage: tdpc-net {role}"), p.stderr


def test_the_command_line_judges_a_scenario_before_scipy_loads():
    code = ("import sys, tdpc_net.runtime.cli as cli; "
            "cli.scenario_from_args(cli.build_parser().parse_args(['simulate', '--scenario', 'wall-contact'])); "
            "print(sorted(m for m in ('scipy', 'rerun', 'zenoh') if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"
