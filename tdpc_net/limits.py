"""The bounds a controller's corrections run within: caps, the predictor's force limit, the loop guard.

Stated (the paper's, docs/design.md §1.4: ``|f̂_s| ≤ 2 N``, ``|f_PC| ≤ 2 N``,
``|v_PC| ≤ 0.5 m/s``, no loop guard) or derived from the scenario
(docs/design.md §3.13), so that they follow the environment and the operator:
with ``x_a = a/(2πf)`` and ``a`` the operator's command amplitudes,

    F = K·x_a + B·a                       the environment force the command asks for
    f̂_s, f_PC bounded by FORCE_MARGIN·F     (10·F = 2.15 N in the paper scenario)
    v_PC bounded by V_PC_FACTOR·a           (the correction never asks more than stopping the command)

The loop guard keeps the gain of the slave correction's inner loop
``v_PC → v_sd → f̂_s → v_PC``, ``α_s·|γ1|``, at most ``loop_gain_max`` (< 1: no
alternating-sign chatter at the Nyquist frequency); ``inf`` is no guard.
"""

from __future__ import annotations

import math
from typing import NamedTuple

#: the derived force bounds, in units of the environment force the command asks for
FORCE_MARGIN = 10.0
#: the derived bound on |v_PC|, in units of the operator's command amplitude
V_PC_FACTOR = 2.0


class Limits(NamedTuple):
    """What a controller's corrections and prediction are bounded by."""

    f_max_N: float          #: |f̂_s| ≤ f_max_N (the predictor's saturation)
    f_pc_max_N: float       #: |f_PC| ≤ f_pc_max_N
    v_pc_max_mps: float     #: |v_PC| ≤ v_pc_max_mps (the master's and the slave's own)
    loop_gain_max: float    #: α_s·|γ1| ≤ loop_gain_max; inf: no guard


def derived(*, force_scale_N: float, amplitude_mps: float, loop_gain_max: float) -> Limits:
    """The limits that follow the environment's force ``F`` at the command's excursion and its amplitude ``a``.

    ``force_scale_N`` is F (``K·x_a + B·a`` for the spring–damper; the environment's
    :meth:`force_scale_N` at the stiffest K of a run, :mod:`tdpc_net.environment`).
    """
    F = force_scale_N
    f = FORCE_MARGIN * F if F > 0.0 else math.inf
    v = V_PC_FACTOR * amplitude_mps if amplitude_mps > 0.0 else math.inf
    return Limits(f_max_N=f, f_pc_max_N=f, v_pc_max_mps=v, loop_gain_max=loop_gain_max)
