"""Controllers from other packages (tdpc_net.controllers.catalog.plugged): a real distribution on the path.

The distribution is what ``pip install`` leaves in site-packages — a module and its
``.dist-info`` with ``entry_points.txt`` — written into a folder that the commands
get on ``PYTHONPATH``, so that nothing is installed into the environment the other
tests run in.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tdpc_net.controllers import catalog
from tdpc_net.runtime.child import command

CONTROLLER = '''
"""A plugged controller: constant damping at the master, the command as sent at the slave."""
from tdpc_net.controllers.catalog import ControllerInfo, PluggedController
from tdpc_net.controllers.interface import MasterControl, SlaveControl


class DampedMaster(MasterControl):
    def __init__(self, scenario):
        self.b_Nspm = 0.5

    def step(self, n, v_m, newest_n, port, tick):
        tick.P_m_W = tick.f_md_N * v_m
        tick.alpha_m = self.b_Nspm
        tick.f_pc_N = self.b_Nspm * v_m          # f_PC = α_m·v_m (eq. 23): it dissipates


class PlainSlave(SlaveControl):
    def __init__(self, scenario):
        pass


CONTROLLER = PluggedController(info=ControllerInfo("damped", "0.5 N·s/m of damping at the master"),
                               master=DampedMaster, slave=PlainSlave)
NOT_ONE = "a string"
'''


def distribution(site: Path, entry_points: str) -> dict[str, str]:
    """``tdpc-damped`` 0.1 in ``site``: its module, its metadata, its entry points; the environment that sees it."""
    site.mkdir(parents=True, exist_ok=True)
    (site / "tdpc_damped.py").write_text(CONTROLLER, encoding="utf-8")
    info = site / "tdpc_damped-0.1.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: tdpc-damped\nVersion: 0.1\n", encoding="utf-8")
    (info / "entry_points.txt").write_text(f"[tdpc_net.controllers]\n{entry_points}\n", encoding="utf-8")
    return {"PYTHONPATH": str(site)}


@pytest.fixture
def damped(tmp_path) -> dict[str, str]:
    return distribution(tmp_path / "site", "damped = tdpc_damped:CONTROLLER")


def tdpc_net(env: dict[str, str], *argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([*command(), *argv], capture_output=True, text=True, timeout=300,
                          env={**os.environ, **env})


def test_controllers_lists_the_built_in_and_the_plugged_ones(damped):
    p = tdpc_net(damped, "controllers")
    lines = p.stdout.splitlines()
    assert p.returncode == 0 and lines[0].startswith("none ") and len(lines) == 8
    assert lines[-1].split() == ["damped", "0.5", "N·s/m", "of", "damping", "at", "the", "master", "[tdpc-damped]"]


def test_a_plugged_controller_runs_in_simulate_and_compare_like_a_built_in_one(damped, tmp_path):
    p = tdpc_net(damped, "simulate", "--controller", "damped", "--duration", "5", "--json")
    m = json.loads(p.stdout)
    assert p.returncode == 0 and m["controller"] == "damped" and m["stable"]
    assert m["peak_f_pc_N"] > 0.01                      # its damping acted
    p = tdpc_net(damped, "compare", "--offline", "--controller", "damped", "ptdpc-anchored", "--duration", "5",
                 "--out", str(tmp_path / "cmp"))
    assert p.returncode == 0, p.stderr
    assert "damped" in p.stdout and "ptdpc-anchored" in p.stdout


def test_a_plugged_controller_runs_in_a_real_time_demo(demo, damped):
    d = demo("--controller", "damped", "--duration", "3", "--json", env=damped)
    rc, out = d.finish()
    m = json.loads(out)
    assert rc == 0 and m["controller"] == "damped" and m["stable"] and m["peak_f_pc_N"] > 0.01


@pytest.mark.realtime
def test_a_plugged_controller_is_soaked_and_judged_like_a_built_in_one(damped, tmp_path):
    p = tdpc_net(damped, "soak", "--profile", "paper", "--controller", "damped", "--duration", "3",
                 "--out", str(tmp_path / "soak"))
    run, = json.loads((tmp_path / "soak" / "report.json").read_text(encoding="utf-8"))["runs"]
    assert (run["profile"], run["controller"], run["duration_s"]) == ("paper", "damped", 3.0)
    # constant damping is no passivity controller: under the paper's delay the soak finds it out
    assert not run["passed"] and run["min_W_true_J"] < run["summary"]["passive_bound_J"]
    assert p.returncode != 0 and "paper damped: FAIL" in p.stderr


@pytest.mark.parametrize("entry, match", [
    ("damped = tdpc_damped:NOT_ONE", r"entry point 'damped' = 'tdpc_damped:NOT_ONE' of tdpc-damped is a str, "
                                     r"not a tdpc_net PluggedController"),
    ("other = tdpc_damped:CONTROLLER", r"entry point 'other' .* its info names it 'damped'"),
    ("wave = tdpc_damped:CONTROLLER", r"entry point 'wave' .* its info names it 'damped'"),
    ("damped = no_such_module:CONTROLLER", r"entry point 'damped' .* does not load: ModuleNotFoundError"),
])
def test_a_bad_plugin_is_named_with_its_package(tmp_path, entry, match, monkeypatch):
    site = tmp_path / "site"
    distribution(site, entry)
    monkeypatch.syspath_prepend(str(site))
    catalog.plugged.cache_clear()
    try:
        with pytest.raises(catalog.PluginError, match=match):
            catalog.plugged()
    finally:
        sys.modules.pop("tdpc_damped", None)
        catalog.plugged.cache_clear()


def test_a_plugin_may_not_take_a_built_in_name(tmp_path, monkeypatch):
    site = tmp_path / "site"
    distribution(site, "wave = tdpc_damped:CONTROLLER")
    (site / "tdpc_damped.py").write_text(CONTROLLER.replace('ControllerInfo("damped"', 'ControllerInfo("wave"'),
                                         encoding="utf-8")
    monkeypatch.syspath_prepend(str(site))
    catalog.plugged.cache_clear()
    try:
        with pytest.raises(catalog.PluginError, match=r"the name 'wave' is taken"):
            catalog.plugged()
    finally:
        sys.modules.pop("tdpc_damped", None)
        catalog.plugged.cache_clear()


def test_an_unknown_controller_names_the_plugged_ones_too(damped):
    p = tdpc_net(damped, "simulate", "--controller", "dampd")
    assert p.returncode == 2
    assert "unknown controller 'dampd'; choose one of none, tdpa" in p.stderr and "wave, damped" in p.stderr
