"""The limits a controller runs within, derived from the environment and the operator, in closed form."""

import math

from tdpc_net.limits import FORCE_MARGIN, V_PC_FACTOR, Limits, derived
from tdpc_net.scenario import Scenario


def _derived(**overrides) -> Limits:
    return Scenario().with_overrides({"controller.derived_caps": True, "controller.loop_gain_max": 0.25,
                                      **overrides}).limits


def test_derived_limits_are_the_force_and_velocity_the_command_asks_for_with_a_margin():
    lim = _derived(**{"environment.K": 100.0})
    F = 100.0 * 0.24 / (4 * math.pi) + 0.5 * 0.24            # K·a/(2πf) + B·a
    assert lim == Limits(f_max_N=FORCE_MARGIN * F, f_pc_max_N=FORCE_MARGIN * F,
                         v_pc_max_mps=V_PC_FACTOR * 0.24, loop_gain_max=0.25)
    assert lim.f_max_N > 20.0                                  # the stated 2 N is sized for K = 5


def test_the_paper_scenario_s_derived_limits_are_its_stated_ones_within_a_tenth():
    lim = _derived()
    assert abs(lim.f_max_N - 2.0) < 0.2 and abs(lim.f_pc_max_N - 2.0) < 0.2 and abs(lim.v_pc_max_mps - 0.5) < 0.05


def test_nothing_to_scale_by_is_no_limit():
    lim = derived(force_scale_N=0.0, amplitude_mps=0.0, loop_gain_max=math.inf)
    assert lim[:3] == (math.inf, math.inf, math.inf)


def test_a_stiffness_step_scales_by_the_stiffest_K_and_a_multisine_by_its_peaks():
    stepped = _derived(**{"environment.K_steps": [[5.0, 100.0], [10.0, 20.0]]})
    assert stepped == _derived(**{"environment.K": 100.0})
    multi = _derived(**{"operator.excitation": "multisine", "operator.frequencies_hz": [1.0, 4.0],
                        "operator.amplitudes_mps": [0.1, 0.2]})
    a, x_a = 0.3, 0.1 / (2 * math.pi) + 0.2 / (8 * math.pi)
    F = 5.0 * x_a + 0.5 * a
    assert math.isclose(multi.f_max_N, FORCE_MARGIN * F, rel_tol=1e-12)
    assert math.isclose(multi.v_pc_max_mps, V_PC_FACTOR * a, rel_tol=1e-12)


def test_hunt_crossley_scales_by_its_own_force_law():
    lim = _derived(**{"environment.model": "hunt-crossley", "environment.K": 2000.0,
                      "environment.exponent": 1.5, "environment.damping_s_per_m": 0.3})
    x_a, a = 0.24 / (4 * math.pi), 0.24
    assert math.isclose(lim.f_max_N, FORCE_MARGIN * 2000.0 * x_a ** 1.5 * (1 + 0.3 * a), rel_tol=1e-12)
