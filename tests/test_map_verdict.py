"""A map cell's verdict: the early stop and the longer window give every cell the verdict of the full run."""

import math

import pytest

from tdpc_net import metrics, profiles
from tdpc_net.maps.cell import CellSpec
from tdpc_net.maps.verdict import WINDOW_S, VerdictWindow, judged
from tdpc_net.scenario import Scenario
from tdpc_net.simulator import simulate, with_profile_delays

SHORT_S, WINDOW = 4.0, VerdictWindow(12.0)


def full_verdict(sc: Scenario, duration_s: float, profile=None) -> bool:
    return metrics.compute(simulate(sc.with_overrides({"timing.duration_s": duration_s}), profile=profile))["stable"]


def test_every_cell_of_a_small_map_has_the_verdict_of_its_full_run():
    """Cells that stop early, cells judged on their own 4 s and cells run on to the 12 s window."""
    base = Scenario().with_overrides({"timing.duration_s": SHORT_S})
    seen = {"stopped": 0, "own": 0, "window": 0}
    for controller in ("none", "tdpa", "ptdpc"):
        for round_trip_s in (0.1, 0.5):
            for K in (20.0, 200.0):
                sc = base.with_overrides({"controller.name": controller, "delay.tf_s": round_trip_s / 2,
                                          "delay.tb_s": round_trip_s / 2, "environment.K": K})
                cell = judged(sc, profile=None, window=WINDOW)
                if cell["stopped_s"] is not None:               # stopped: unstable, and so is the whole run
                    seen["stopped"] += 1
                    assert cell["stopped_s"] < SHORT_S and cell["duration_s"] == cell["stopped_s"]
                    assert not cell["stable"] and not full_verdict(sc, SHORT_S)
                elif cell["verdict_s"] == SHORT_S:
                    seen["own"] += 1
                    assert cell["stable"] == full_verdict(sc, SHORT_S)
                else:                                             # judged on the window, the same run on
                    seen["window"] += 1
                    assert cell["verdict_s"] == WINDOW.window_s
                    assert cell["stable"] == full_verdict(sc, WINDOW.window_s)
                    assert cell["duration_s"] == SHORT_S       # the other metrics: its own duration
                    assert cell["v_growth_last_vs_second_quarter"] > WINDOW.undecided_growth(SHORT_S, 1.5)
    assert all(seen.values()), seen                 # the map has cells of each kind


def test_a_stopped_cell_ran_only_to_its_stop():
    sc = Scenario().with_overrides({"controller.name": "none", "delay.tf_s": 0.05, "delay.tb_s": 0.05,
                                    "environment.K": 200.0, "timing.duration_s": 20.0})
    cell = judged(sc, profile=None, window=WINDOW)
    assert cell["stopped_s"] == 1.0 and not cell["stable"]
    assert cell["peak_v_m_mps"] > cell["stable_v_bound_mps"] or not math.isfinite(cell["peak_v_m_mps"])


def test_the_boundary_cell_a_20_s_growth_test_calls_unstable_is_judged_on_120_s():
    """paper, K = 20.25: a growing oscillation the controller catches at ~18 s, bounded over 120 s."""
    prof = profiles.load("paper")
    sc = with_profile_delays(Scenario().with_overrides({"environment.K": 20.25}), prof)
    plain = metrics.compute(simulate(sc, profile=prof))
    assert not plain["stable"] and plain["v_growth_last_vs_second_quarter"] > 1.5
    cell = judged(sc, profile=prof, window=VerdictWindow(120.0))
    assert cell["stable"] and cell["verdict_s"] == 120.0 and cell["verdict_growth"] < 1.5
    assert cell["stable"] == full_verdict(sc, 120.0, prof)
    assert cell["rms_track_mps"] == plain["rms_track_mps"]      # the rest is the 20 s run's


def test_the_undecided_growth_is_what_a_steady_growth_failing_over_the_window_shows():
    w = VerdictWindow(120.0)
    assert w.undecided_growth(20.0, 1.5) == pytest.approx(1.5 ** (1 / 6))
    assert w.undecided_growth(120.0, 1.5) == math.inf and VerdictWindow(0.0).undecided_growth(20.0, 1.5) == math.inf


@pytest.mark.parametrize("window", [-1.0, math.nan, math.inf])
def test_a_bad_verdict_window_is_named(window):
    with pytest.raises(ValueError, match="verdict window"):
        CellSpec(Scenario(), verdict_window_s=window)


def test_the_window_is_part_of_a_cells_key():
    assert CellSpec(Scenario()).key() != CellSpec(Scenario(), verdict_window_s=60.0).key()


def test_the_map_commands_help_names_the_default_window():
    from tdpc_net.runtime.cli import build_parser
    text = build_parser()._subparsers._group_actions[0].choices["map"].format_help()
    assert f"default: {WINDOW_S:g} s" in " ".join(text.split())
