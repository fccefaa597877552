"""Stability maps on Dask: the cells of the local executor to the bit, a worker killed mid-map, a scheduler
lost, the command through ``--dask local`` and ``--dask ADDRESS``, and the extra missing.

Every cluster binds 127.0.0.1 with no dashboard; every process a test starts, it stops (its process group).
"""

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from tdpc_net.maps.cache import CellCache
from tdpc_net.maps.cell import CellSpec
from tdpc_net.maps.executor import ExecutorError, ProcessExecutor, run_cells
from tdpc_net.runtime.child import command
from tdpc_net.scenario import Scenario

distributed = pytest.importorskip("distributed")

from tdpc_net.maps.dask_executor import DaskExecutor, task_key  # noqa: E402  (needs distributed)

#: 3 × 3 short cells (2 s at ΔT = 10 ms), and the map's command-line axes of the same grid
GRID = [{"environment.K": k, "operator.B_h": b} for b in (0.6, 1.0, 1.4) for k in (5.0, 20.0, 50.0)]
AXES = ("environment.K=5,20,50", "operator.B_h=0.6,1,1.4")
SHORT = Scenario().with_overrides({"timing.duration_s": 2.0})
#: cells long enough (≈ 0.2 s each) that a worker is busy with one when it is killed
LONG = Scenario().with_overrides({"timing.duration_s": 5.0, "timing.dt_s": 0.001})


def specs(base: Scenario) -> list[CellSpec]:
    return [CellSpec(base.with_overrides(o)) for o in GRID]


def same(a, b) -> bool:
    """Equal to the bit, NaN included."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():                                   # a condition, not a sleep
        assert time.monotonic() < deadline, f"{what}: not within {timeout:g} s"
        threading.Event().wait(0.02)


@pytest.fixture(scope="module")
def local_short(tmp_path_factory):
    """The short grid's cells on the local executor, one by one."""
    return run_cells(specs(SHORT), cache=CellCache(tmp_path_factory.mktemp("local")), executor=ProcessExecutor(1))


def stop_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def tdpc_map(*args: str, timeout: float = 300) -> tuple[int, str, str]:
    proc = subprocess.Popen([*command(), "map", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        return proc.returncode, out, err
    finally:
        stop_group(proc)                                     # the cluster it started, if any is left


@pytest.fixture
def scheduler(tmp_path):
    """A ``dask scheduler`` and a ``dask worker`` of 2 processes, on 127.0.0.1, as subprocesses: its address."""
    file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs = [subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(file)], stdout=subprocess.DEVNULL,
                              stderr=open(tmp_path / "scheduler.log", "w"), start_new_session=True)]
    try:
        wait_for(lambda: file.is_file() and file.stat().st_size > 0, 60, "the scheduler's file")
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen([*dask, "worker", address, "--host", "127.0.0.1", "--nworkers", "2",
                                       "--nthreads", "1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                                      stderr=open(tmp_path / "worker.log", "w"), start_new_session=True))
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, procs[0]
    finally:
        for p in reversed(procs):
            stop_group(p)


def test_a_local_cluster_gives_the_cells_of_the_local_executor_and_the_cache_runs_nothing_twice(tmp_path, local_short):
    seen: list[tuple[int, bool]] = []
    with DaskExecutor("local", workers=2) as ex:
        assert ex.where == "a local Dask cluster of 2 workers"
        on_dask = run_cells(specs(SHORT), cache=CellCache(tmp_path), executor=ex, done=lambda i, c, m: seen.append((i, c)))
        client = ex.connect()
        info = client.scheduler_info()
        assert len(info["workers"]) == 2 and all(w["nthreads"] == 1 for w in info["workers"].values())
        assert info["address"].startswith("tcp://127.0.0.1:")
    assert same(on_dask, local_short)
    assert sorted(i for i, _ in seen) == list(range(9)) and not any(c for _, c in seen)
    assert all(same(CellCache(tmp_path).get(s.key()), m) for s, m in zip(specs(SHORT), local_short))
    idle = DaskExecutor("local", workers=2)                  # every cell cached: no cluster is started
    again: list[bool] = []
    assert same(run_cells(specs(SHORT), cache=CellCache(tmp_path), executor=idle, done=lambda i, c, m: again.append(c)),
                local_short)
    assert again == [True] * 9 and idle._client is None
    idle.close()


def test_a_worker_killed_mid_map_has_its_cells_run_elsewhere_and_the_map_gives_the_same_table(tmp_path):
    reference = run_cells(specs(LONG), cache=CellCache(tmp_path / "local"), executor=ProcessExecutor(2))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client, \
            DaskExecutor(cluster.scheduler_address) as ex:
        pids = set(client.run(os.getpid).values())
        assert len(pids) == 2 and os.getpid() not in pids
        killed: list[int] = []

        def done(i: int, cached: bool, metrics: dict) -> None:   # once the first cell is in, kill a worker mid-cell
            if not killed:
                victim = min(pids)
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)

        on_dask = run_cells(specs(LONG), cache=CellCache(tmp_path / "dask"), executor=ex, done=done)
        # the scheduler's log of transitions: each time a cell was given to a worker to run
        starts = client.run_on_scheduler(
            lambda dask_scheduler, keys: [t.key for t in dask_scheduler.story(*keys) if t.finish == "processing"],
            keys=[task_key(s.key()) for s in specs(LONG)])
        now = set(client.run(os.getpid).values())
    assert killed and killed[0] not in now                  # the worker was killed (its nanny started another)
    assert len(starts) > len(set(starts)) == 9              # a cell was lost with it, and run again elsewhere
    assert same(on_dask, reference)


def test_a_cell_whose_workers_all_die_stops_the_map_and_names_the_cell(tmp_path):
    import dask
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                     dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client, \
            DaskExecutor(cluster.scheduler_address) as ex:
        pids = sorted(client.run(os.getpid).values())

        def done(i: int, cached: bool, metrics: dict) -> None:   # the first cell in: kill a worker, busy with a cell
            if len(pids) == 2:
                os.kill(pids.pop(), signal.SIGKILL)

        with pytest.raises(ExecutorError, match=r"cell \w+: 1 worker died running it \(the last tcp://127\.0\.0\.1:"):
            run_cells(specs(LONG), cache=CellCache(tmp_path), executor=ex, done=done)
    assert 1 <= len(list((tmp_path / "cells").glob("*.json"))) < 9


def test_the_map_command_on_a_local_cluster_writes_the_table_of_the_local_executor(tmp_path):
    rc, out, err = tdpc_map(*AXES, "--duration", "2", "--jobs", "1", "--out", str(tmp_path / "local"))
    assert rc == 0, err
    rc, out, err = tdpc_map(*AXES, "--duration", "2", "--dask", "local", "--jobs", "2", "--out", str(tmp_path / "d"))
    assert rc == 0, err
    assert "9 cells on a local Dask cluster of 2 workers" in err and "| ptdpc-anchored | constant | 9 |" in out
    assert (tmp_path / "d" / "cells.csv").read_bytes() == (tmp_path / "local" / "cells.csv").read_bytes()


def test_the_map_command_runs_on_a_scheduler_by_its_address(tmp_path, scheduler, local_short):
    address, _ = scheduler
    rc, out, err = tdpc_map(*AXES, "--duration", "2", "--dask", address, "--out", str(tmp_path / "m"))
    assert rc == 0, err
    assert f"9 cells on the Dask cluster at {address}" in err
    assert len((tmp_path / "m" / "cells.csv").read_text(encoding="utf-8").splitlines()) == 1 + 9
    cache = CellCache(tmp_path / "m")                        # what the client cached as the cells came back
    assert all(same(cache.get(s.key()), m) for s, m in zip(specs(SHORT), local_short))


def test_a_lost_scheduler_stops_the_map_which_resumes_from_its_cache(tmp_path, scheduler):
    address, scheduler_proc = scheduler
    out = tmp_path / "m"
    args = (*AXES, "--duration", "10", "--dt", "0.001", "--verdict-window", "0",   # ≈ 0.4 s a cell: time to kill
            "--out", str(out))
    proc = subprocess.Popen([*command(), "map", *args, "--dask", address], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_for(lambda: any((out / "cells").glob("*.json")), 120, "a first finished cell")
        stop_group(scheduler_proc)
        _, err = proc.communicate(timeout=120)
    finally:
        stop_group(proc)
    assert proc.returncode == 1, err
    assert f"lost the Dask scheduler at {address}; the cells that finished are in the map's cache: run the same " \
        "command again to resume" in err and "Traceback" not in err
    finished = len(list((out / "cells").glob("*.json")))
    assert 1 <= finished < 9 and not (out / "cells.csv").exists()
    rc, _, err = tdpc_map(*args, "--jobs", "2")
    assert rc == 0, err
    assert f"({finished} from the cache)" in err
    long = [CellSpec(s.scenario, verdict_window_s=0.0) for s in specs(LONG.with_overrides({"timing.duration_s": 10.0}))]
    reference = run_cells(long, cache=CellCache(out), executor=ProcessExecutor(1))          # all cached now
    import csv
    rows = list(csv.DictReader((out / "cells.csv").read_text(encoding="utf-8").splitlines()))
    assert [float(r["min_E_cont_J"]) for r in rows] == [m["min_E_cont_J"] for m in reference]


def test_an_unreachable_scheduler_is_named(tmp_path):
    with socket.socket() as s:                               # a loopback port that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ex = DaskExecutor(f"tcp://127.0.0.1:{port}", connect_timeout_s=1)
    with pytest.raises(ExecutorError, match=f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port} within 1 s"):
        run_cells(specs(SHORT)[:1], cache=CellCache(tmp_path), executor=ex)


def test_without_distributed_dask_is_bad_input_that_names_the_extra(tmp_path):
    code = ("import sys; sys.modules['distributed'] = None; from tdpc_net.runtime.cli import main; "
            f"sys.exit(main(['map', *{AXES!r}, '--duration', '2', '--dask', 'local', '--out', {str(tmp_path)!r}]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "pip install 'tdpc-net[dask]'" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "cells.csv").exists() and not any((tmp_path / "cells").glob("*.json"))


def test_the_dask_bench_times_one_map_on_1_and_2_workers_and_processes():
    from tdpc_net.runtime import bench
    b = bench.run_dask(cells=4, duration_s=2.0)
    assert (b["cells"], b["duration_s"], b["dt_s"]) == (4, 2.0, 0.01)
    runs = ("dask_1_workers", "dask_2_workers", "processes_1", "processes_2")
    assert all(b[r]["map_s"] > 0 and b[r]["cells_per_s"] == pytest.approx(4 / b[r]["map_s"]) for r in runs)
    assert all(b[r]["start_s"] > 0 and b[r]["warm_s"] > 0 for r in runs[:2])
    assert b["dask_speedup_2_vs_1"] == b["dask_1_workers"]["map_s"] / b["dask_2_workers"]["map_s"]
    assert b["processes_speedup_2_vs_1"] == b["processes_1"]["map_s"] / b["processes_2"]["map_s"]
    assert 0 < b["floor"]["speedup_2_vs_1"] == 2 * b["floor"]["one_process_s"] / b["floor"]["two_processes_s"]
