"""``tdpc-net compare`` as users run it: the matrix offline and in real time, a table, a
recording per cell, and a parameter sweep drawn as a picture."""

import json
import os
import signal
import subprocess
from pathlib import Path

import pytest

from tdpc_net.runtime.compare import parse_sweep
from tdpc_net import metrics, profiles
from tdpc_net.io import readback
from tdpc_net.scenario import Scenario, ScenarioError
from tdpc_net.simulator import simulate
from tests.realrun import verified
from tdpc_net.runtime.child import command


def compare(*args, timeout=300):
    proc = subprocess.Popen([*command(), "compare", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        return proc.returncode, out, err
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)          # the demos it started, if any is left
        except ProcessLookupError:
            pass
        proc.wait()


def test_offline_matrix_gives_a_table_a_json_and_a_recording_per_cell(tmp_path):
    rc, out, err = compare("--profile", "paper", "lossy", "--controller", "ptdpc-deriv", "tdpn", "wave",
                           "--duration", "6", "--out", str(tmp_path))
    assert rc == 0, err
    doc = json.loads((tmp_path / "comparison.json").read_text())
    assert doc["mode"] == "offline"
    cells = [(r["profile"], r["controller"]) for r in doc["runs"]]
    assert cells == [(p, c) for p in ("paper", "lossy") for c in ("ptdpc-deriv", "tdpn", "wave")]
    md = (tmp_path / "comparison.md").read_text()
    assert md == out and md.count("| tdpn |") == 2 and "### lossy" in md
    for r in doc["runs"]:
        # each cell is the simulator's own result, and its recording reads back to the same figures
        sc = Scenario().with_overrides({"controller.name": r["controller"], "timing.duration_s": 6.0})
        direct = metrics.compute(simulate(sc, profile=profiles.load(r["profile"])))
        assert r["min_W_true_J"] == pytest.approx(direct["min_W_true_J"], abs=1e-12)
        assert r["rms_force_transparency_N"] == pytest.approx(direct["rms_force_transparency_N"])
        rec = verified(r["recording"])
        again = metrics.compute(readback.load_result(rec))
        assert again["min_W_true_J"] == pytest.approx(r["min_W_true_J"], abs=1e-9)
        passive = "yes" if r["passive"] else "**no**"
        assert f"| {r['controller']} | yes | {passive} | {r['min_W_true_J']:+.4f} |" in md


def test_several_scenarios_give_a_table_each_with_their_own_figures(tmp_path):
    from tdpc_net.scenario import load
    rc, out, err = compare("--scenario", "paper", "wall-contact", "--controller", "ptdpc-anchored", "none",
                           "--duration", "3", "--out", str(tmp_path))
    assert rc == 0, err
    doc = json.loads((tmp_path / "comparison.json").read_text())
    cells = [(r["scenario"], r["controller"]) for r in doc["runs"]]
    assert cells == [(s, c) for s in ("paper", "wall-contact") for c in ("ptdpc-anchored", "none")]
    assert "### paper, paper (3 s, ΔT = 10 ms)" in out and "### wall-contact, paper (3 s, ΔT = 10 ms)" in out
    for r in doc["runs"]:
        sc = load(r["scenario"]).with_overrides({"controller.name": r["controller"], "timing.duration_s": 3.0})
        direct = metrics.compute(simulate(sc, profile=profiles.load("paper")))
        for key in ("min_W_true_J", "contact_fraction", "peak_impulse_N", "theta_rel_error"):
            assert r["summary"][key] == direct[key], (r["scenario"], r["controller"], key)
        assert Path(r["recording"]).name == f"{r['scenario']}-paper-{r['controller']}.rrd"
    assert doc["runs"][2]["summary"]["contact_fraction"] < 1.0 == doc["runs"][0]["summary"]["contact_fraction"]
    rc, _, err = compare("--scenario", "paper", "wall-contact", "--sweep", "environment.K=5,20",
                         "--out", str(tmp_path / "sweep"))
    assert rc == 2 and "compare --sweep sweeps one scenario" in err


def test_a_sweep_draws_where_each_controller_stays_passive(tmp_path):
    rc, out, err = compare("--controller", "none", "tdpn", "--duration", "8", "--sweep", "round_trip_s=0,0.5",
                           "--out", str(tmp_path))
    assert rc == 0, err
    doc = json.loads((tmp_path / "comparison.json").read_text())
    assert len(doc["sweeps"]) == 1                     # a round trip replaces the profile: one sweep
    cell = {(c["controller"], c["value"]): c for c in doc["sweeps"][0]["cells"]}
    # Fig. 3 vs Fig. 4: without delay the sampled W_true stays ≥ 0 (8 s: 0) and the network is stable,
    # but the held force at the master generates energy (E_cont −6.6 mJ); with delay it diverges
    assert cell[("none", 0.0)]["stable"] and cell[("none", 0.0)]["min_W_true_J"] == 0.0
    assert not cell[("none", 0.0)]["passive"] and cell[("none", 0.0)]["min_E_cont_J"] < -1e-3
    assert not cell[("none", 0.5)]["passive"] and cell[("none", 0.5)]["min_W_true_J"] < -1e-2
    assert cell[("tdpn", 0.5)]["passive"] and cell[("tdpn", 0.5)]["stable"]
    svg = (tmp_path / "comparison.svg").read_text()
    assert svg.startswith("<svg") and svg.count("<rect x=") == 4 + 3                # 2×2 cells + legend
    assert "![sweep](comparison.svg)" in out
    # the Markdown cell gives the verdict and both energies beside the bound, in mJ
    none_0 = cell[("none", 0.0)]
    assert f"not passive {none_0['min_E_cont_J'] * 1e3:+.3f} / +0.000 / {none_0['passive_bound_J'] * 1e3:+.3f}" in out
    assert "| none | not passive" in out and "**unstable**" in out


def test_a_sweep_runs_on_every_profile_given(tmp_path):
    rc, out, err = compare("--controller", "tdpn", "--profile", "paper", "zero", "--duration", "4",
                           "--sweep", "environment.K=5,20", "--save-sweep", "--out", str(tmp_path))
    assert rc == 0, err
    doc = json.loads((tmp_path / "comparison.json").read_text())
    assert [Path(s["profile"]).stem for s in doc["sweeps"]] == ["paper", "zero"]
    assert [[c["value"] for c in s["cells"]] for s in doc["sweeps"]] == [[5.0, 20.0]] * 2
    for stem in ("paper", "zero"):
        assert (tmp_path / f"comparison-{stem}.svg").read_text().startswith("<svg")
        assert f"![sweep](comparison-{stem}.svg)" in out and f"profile {stem}" in out
        assert sorted(p.name for p in tmp_path.glob(f"sweep-{stem}-*.rrd")) == [
            f"sweep-{stem}-tdpn-20.rrd", f"sweep-{stem}-tdpn-5.rrd"]
    # the zero-delay cells differ from the delayed ones: each sweep ran on its own profile
    assert doc["sweeps"][0]["cells"][0]["rms_track_mps"] != doc["sweeps"][1]["cells"][0]["rms_track_mps"]


@pytest.mark.parametrize("text, match", [
    ("environment.K", r"expected KEY=V1,V2"),
    ("environment.Q=1,2", r"unknown key 'environment\.Q'"),
    ("environment.K=1,x", r"the values must be numbers"),
    ("environment.K=1", r"at least two values"),
    ("round_trip_s=-1,1", r"cannot be negative"),
])
def test_a_bad_sweep_is_named(text, match):
    with pytest.raises(ScenarioError, match=match):
        parse_sweep(text)


@pytest.mark.realtime
def test_realtime_cells_are_real_runs_of_both_new_controllers(tmp_path):
    """tdpn and wave in the real processes, through a lossy relay: passive, stable, recorded."""
    rc, out, err = compare("--realtime", "--profile", "lossy", "--controller", "tdpn", "wave",
                           "--duration", "5", "--out", str(tmp_path))
    assert rc == 0, err
    doc = json.loads((tmp_path / "comparison.json").read_text())
    assert doc["mode"] == "realtime" and len(doc["runs"]) == 2
    for r in doc["runs"]:
        s = r["summary"]
        assert s["realtime"] and s["stable"] and s["passive"], s
        assert s["network"]["fwd_dropped"] + s["network"]["bwd_dropped"] > 0      # the loss was real
        rec = verified(r["recording"])
        cols = rec.columns("slave")
        if r["controller"] == "tdpn":
            assert s["min_W_J"] >= -1e-4 and cols["E_diss_s_J"][-1] > 0.0       # the slave corrected itself
        else:
            assert abs(cols["u_sqrtW"]).max() > 0.0 and s["pc_activations"] == 0
