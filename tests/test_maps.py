"""Stability maps: axes, cells and their keys, the cache, the executor, the table and the command."""

import json
import subprocess

import pytest

from tdpc_net.maps import table
from tdpc_net.maps.axes import Axis, parse_axis
from tdpc_net.maps.cache import CellCache
from tdpc_net.maps.cell import CellSpec, run_cell
from tdpc_net.maps.executor import ProcessExecutor, run_cells
from tdpc_net.runtime.child import command
from tdpc_net.scenario import Scenario, ScenarioError

SHORT = Scenario().with_overrides({"timing.duration_s": 2.0})


def same(a, b) -> bool:
    """Equal to the bit, NaN included (a controller that predicts nothing has NaN errors)."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_an_axis_is_a_list_or_a_range_with_its_ends_as_written():
    assert parse_axis("environment.K=5,20,50") == Axis("environment.K", (5.0, 20.0, 50.0))
    lin = parse_axis("round_trip_s=0:2:5")
    assert lin.values == (0.0, 0.5, 1.0, 1.5, 2.0) and lin.sets_delays
    log = parse_axis("environment.K=1:100:3:log")
    assert log.log and log.values[0] == 1.0 and log.values[-1] == 100.0
    assert log.values[1] == pytest.approx(10.0, rel=1e-12)
    assert parse_axis("round_trip_s=0.4,1").overrides(0.4) == {"delay.tf_s": 0.2, "delay.tb_s": 0.2}
    assert parse_axis("tb_s=0.1,0.3").overrides(0.3) == {"delay.tb_s": 0.3}


@pytest.mark.parametrize("text, match", [
    ("environment.K", "expected KEY=V1,V2"),
    ("environment.nope=1,2", "nope"),
    ("environment.K=5", "at least two values"),
    ("environment.K=1:2:1", "COUNT must be at least 2"),
    ("environment.K=1:2:x", "COUNT 'x' is not a whole number"),
    ("environment.K=0:200:5:log", "a log range needs START and STOP above 0"),
    ("round_trip_s=-1,1", "a delay cannot be negative"),
    ("environment.K=1,inf", "'inf' is not finite"),
    ("environment.K=1:2:3:4", "a range is START:STOP:COUNT"),
])
def test_a_bad_axis_is_named(text, match):
    with pytest.raises(ScenarioError, match=match):
        parse_axis(text)


def test_a_cells_key_is_what_its_result_depends_on(tmp_path):
    a = CellSpec(SHORT, "jitter", 3)
    assert a.key() == CellSpec(SHORT, "jitter", 3).key()
    assert a.key() != CellSpec(SHORT, "jitter", 4).key()
    assert a.key() != CellSpec(SHORT.with_overrides({"environment.K": 6.0}), "jitter", 3).key()
    prof = tmp_path / "p.toml"
    prof.write_text("[forward]\ndelay_ms = 100\n[backward]\ndelay_ms = 100\n", encoding="utf-8")
    before = CellSpec(SHORT, str(prof)).key()
    prof.write_text("[forward]\ndelay_ms = 150\n[backward]\ndelay_ms = 100\n", encoding="utf-8")
    assert CellSpec(SHORT, str(prof)).key() != before               # the file's bytes count


def test_a_seed_replaces_the_profiles_own():
    one, other = run_cell(CellSpec(SHORT, "jitter", 1)), run_cell(CellSpec(SHORT, "jitter", 2))
    assert one["rms_track_mps"] != other["rms_track_mps"]
    assert same(run_cell(CellSpec(SHORT, "jitter", 1)), one)            # and the cell is a pure function


def test_side_by_side_gives_the_cells_of_one_by_one_and_the_cache_runs_nothing_twice(tmp_path):
    specs = [CellSpec(SHORT.with_overrides({"environment.K": k}), "paper") for k in (5.0, 20.0, 50.0)]
    specs.append(specs[0])                                               # the same cell twice: run once
    alone = run_cells(specs, cache=CellCache(tmp_path / "one"), executor=ProcessExecutor(1))
    seen: list[tuple[int, bool]] = []
    together = run_cells(specs, cache=CellCache(tmp_path / "two"), executor=ProcessExecutor(2),
                         done=lambda i, c, m: seen.append((i, c)))
    assert same(together, alone) and same(alone[0], alone[3])
    assert sorted(i for i, _ in seen) == [0, 1, 2, 3] and not any(c for _, c in seen)
    again: list[bool] = []
    assert same(run_cells(specs, cache=CellCache(tmp_path / "two"), executor=ProcessExecutor(2),
                          done=lambda i, c, m: again.append(c)), alone)
    assert again == [True] * 4
    assert len(list((tmp_path / "two" / "cells").glob("*.json"))) == 3


def test_a_cache_file_that_is_not_a_cell_is_run_again(tmp_path):
    cache = CellCache(tmp_path)
    spec = CellSpec(SHORT)
    (cache.folder / f"{spec.key()}.json").write_text("{ cut mid-", encoding="utf-8")
    assert cache.get(spec.key()) is None
    [m] = run_cells([spec], cache=cache, executor=ProcessExecutor(1))
    assert same(cache.get(spec.key()), m)


def _map(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*command(), "map", *args], capture_output=True, text=True, timeout=300)


def test_the_map_command_tables_every_cell_and_resumes_from_its_cache(tmp_path):
    out = tmp_path / "m"
    first = _map("round_trip_s=0,0.5", "environment.K=5,50", "--duration", "2", "--out", str(out))
    assert first.returncode == 0, first.stderr
    assert "| ptdpc-anchored | constant | 4 |" in first.stdout
    csv_text = (out / "cells.csv").read_text(encoding="utf-8").splitlines()
    assert csv_text[0].startswith("controller,profile,seed,round_trip_s,environment.K,")
    assert len(csv_text) == 1 + 4
    meta = table.read_metadata(out / "cells.parquet")
    assert meta["command"].startswith("tdpc-net map round_trip_s=0,0.5 environment.K=5,50")
    assert meta["scenario"]["timing"]["duration_s"] == 2.0
    # a bigger map over the same folder runs only the cells it lacks
    second = _map("round_trip_s=0,0.5", "environment.K=5,20,50", "--duration", "2", "--out", str(out))
    assert second.returncode == 0, second.stderr
    assert "6 cells in" in second.stderr and "(4 from the cache)" in second.stderr
    import csv

    import pyarrow.parquet as pq
    before = {(float(r["round_trip_s"]), float(r["environment.K"])): float(r["min_E_cont_J"])
              for r in csv.DictReader(csv_text)}
    after = {(r["round_trip_s"], r["environment.K"]): r["min_E_cont_J"]
             for r in pq.read_table(out / "cells.parquet").to_pylist()}
    assert len(after) == 6 and all(after[k] == v for k, v in before.items())      # the cached cells, to the bit


@pytest.mark.parametrize("args, match", [
    (("environment.K=5,50", "environment.K=1,2"), "both axes sweep environment.K"),
    (("round_trip_s=0,1", "environment.K=5,50", "--profile", "jitter"), "sets constant delays; leave out --profile"),
    (("environment.K=5,50", "operator.B_h=0.6,1", "--seeds", "0"), "--seeds 0: need at least 1"),
    (("environment.K=5,50", "operator.B_h=0.6,1", "--profile", "no-such-profile"), "no-such-profile"),
    (("round_trip_s=0,5", "environment.K=5,50", "--dt", "0.001"), "predictor.history_ticks = 4096 is too short"),
    (("environment.K=5,50", "timing.dt_s=0.01,0.0001", "--profile", "intercontinental"),
     "predictor.history_ticks = 4096 is too short"),
])
def test_a_bad_map_is_named_before_it_runs(tmp_path, args, match):
    p = _map(*args, "--out", str(tmp_path / "bad"))
    assert p.returncode == 2 and match in p.stderr, p.stderr
    assert not (tmp_path / "bad" / "cells.csv").exists()


def test_seeds_repeat_each_cell_of_a_profile(tmp_path):
    import csv
    out = tmp_path / "s"
    p = _map("environment.K=5,50", "operator.B_h=0.6,1.2", "--profile", "jitter", "--seeds", "2",
             "--duration", "2", "--out", str(out))
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader((out / "cells.csv").read_text(encoding="utf-8").splitlines()))
    assert len(rows) == 2 * 2 * 2 and {r["seed"] for r in rows} == {"0", "1"}
    assert {r["profile"] for r in rows} == {"jitter"}
    by_seed = {r["seed"]: r["rms_track_mps"] for r in rows
               if r["environment.K"] == "5.0" and r["operator.B_h"] == "0.6"}
    assert by_seed["0"] != by_seed["1"]                 # the seeds draw different jitter


def test_the_summary_gives_a_point_its_worst_seed_and_the_runs_that_pass():
    from tdpc_net.maps.summary import summary_markdown, worst_over_seeds

    def row(seed, stable, passive, K=5.0):
        return {"controller": "c", "profile": "jitter", "seed": seed, "x": 0.1, "environment.K": K,
                "stable": stable, "passive": passive, "duration_s": 2.0, "verdict_s": 2.0, "stopped_s": None}
    rows = [row(0, True, True), row(1, True, False), row(2, True, True),
            row(0, True, True, K=50.0), row(1, False, False, K=50.0), row(2, True, False, K=50.0)]
    points = worst_over_seeds(rows, "x", "environment.K")
    assert [(p["class"], p["seed"], p["seeds"]) for p in points] == [(1, 1, 3), (2, 1, 3)]
    assert [p["pass_fraction"] for p in points] == [2 / 3, 1 / 3]
    text = summary_markdown("x", 1, "environment.K", 2, rows)
    assert "| c | jitter | 2 | 3 | 0 | 1 | 1 | 3/6 (50 %) | 0 | 0 |" in text


def test_a_map_interrupted_halfway_resumes_with_only_the_missing_cells_and_the_same_table(tmp_path):
    import os
    import signal
    import time

    args = ["round_trip_s=0:1:6", "environment.K=1:100:4:log", "--duration", "10", "--jobs", "2",
            "--verdict-window", "0"]
    whole = _map(*args, "--out", str(tmp_path / "whole"))
    assert whole.returncode == 0, whole.stderr
    out = tmp_path / "cut"
    # Ctrl-C at a terminal: SIGINT at its default, even where this test runs with it ignored (a background job)
    p = subprocess.Popen([*command(), "map", *args, "--out", str(out)], start_new_session=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "cells").glob("*.json"))) < 12 and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.02)                              # polling the cache, the condition waited on
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 130 and "interrupted" in err, err
    kept = {f.name: f.stat().st_mtime_ns for f in (out / "cells").glob("*.json")}
    assert 12 <= len(kept) < 24 and not (out / "cells.csv").exists()
    again = _map(*args, "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert "24 cells in" in again.stderr and f"({len(kept)} from the cache)" in again.stderr
    assert all((out / "cells" / name).stat().st_mtime_ns == t for name, t in kept.items())   # not run again
    assert (out / "cells.csv").read_bytes() == (tmp_path / "whole" / "cells.csv").read_bytes()


def test_the_map_bench_times_the_map_beside_its_cells_one_by_one():
    p = subprocess.run([*command(), "bench", "--map", "--map-side", "2", "--duration", "2"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    b = json.loads(p.stdout)
    assert b["cells"] == 4 and b["axes"] == ["round_trip_s=0:2:2", "environment.K=1:200:2:log"]
    assert b["map_s"] > 0 and b["one_by_one_simulate_s"] > 0 and b["one_by_one_command"]["cells_timed"] == 4
    where = b["one_by_one_where"]
    assert sum(where[k] for k in ("build_s", "ticks_s", "columns_s", "metrics_s")) <= b["one_by_one_simulate_s"]
    assert b["simulated_s"] >= 4 * 2.0 and "meets_target" not in b      # the target is the 50 × 50 map's


def test_a_local_process_that_dies_mid_map_ends_it_with_the_resume_message(tmp_path):
    import os
    import signal
    import time

    out = tmp_path / "m"
    p = subprocess.Popen([*command(), "map", "round_trip_s=0:1:6", "environment.K=1:100:4:log", "--duration", "10",
                          "--jobs", "2", "--out", str(out)], start_new_session=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "cells").glob("*.json"))) < 2 and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.02)
        me = os.getpgid(p.pid)
        workers = [int(d) for d in os.listdir("/proc") if d.isdigit() and int(d) != p.pid
                   and _pgid(int(d)) == me and b"spawn_main" in _cmdline(int(d))]     # not the resource tracker
        assert workers, "no worker process of the map's group"
        os.kill(workers[0], signal.SIGKILL)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 1 and "a process running the map's cells died" in err and "run the same command again" in err
    assert "Traceback" not in err


def _cmdline(pid: int) -> bytes:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read()
    except OSError:
        return b""


def _pgid(pid: int) -> int | None:
    import os
    try:
        return os.getpgid(pid)
    except ProcessLookupError:
        return None
