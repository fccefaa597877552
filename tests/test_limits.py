"""The limits a controller runs within, derived from the environment and the operator, in closed form."""

import math

from tdpc_net.limits import FORCE_MARGIN, V_PC_FACTOR, Limits, derived


def test_derived_limits_are_the_force_and_velocity_the_command_asks_for_with_a_margin():
    lim = derived(K=100.0, B=0.5, amplitude_mps=0.24, frequency_hz=2.0, loop_gain_max=0.25)
    F = 100.0 * 0.24 / (4 * math.pi) + 0.5 * 0.24            # K·a/(2πf) + B·a
    assert lim == Limits(f_max_N=FORCE_MARGIN * F, f_pc_max_N=FORCE_MARGIN * F,
                         v_pc_max_mps=V_PC_FACTOR * 0.24, loop_gain_max=0.25)
    assert lim.f_max_N > 20.0                                  # the stated 2 N is sized for K = 5


def test_the_paper_scenario_s_derived_limits_are_its_stated_ones_within_a_tenth():
    lim = derived(K=5.0, B=0.5, amplitude_mps=0.24, frequency_hz=2.0, loop_gain_max=math.inf)
    assert abs(lim.f_max_N - 2.0) < 0.2 and abs(lim.f_pc_max_N - 2.0) < 0.2 and abs(lim.v_pc_max_mps - 0.5) < 0.05


def test_nothing_to_scale_by_is_no_limit():
    lim = derived(K=0.0, B=0.0, amplitude_mps=0.0, frequency_hz=1.0, loop_gain_max=math.inf)
    assert lim[:3] == (math.inf, math.inf, math.inf)
