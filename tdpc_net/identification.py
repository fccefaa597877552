"""The true ARX model of slave + environment, and how far an estimate is from it (docs/design.md §3.15).

Where the environment is linear (the spring–damper), the map from the held
velocity command ``v_sd`` to the sampled force ``f_s`` is exactly a third-order
difference equation: the zero-order-hold discretisation of the slave plant
(:mod:`tdpc_net.slave_plant`) with state ``z = [x_s, v_s, ξ]``,

    z(n+1) = Φ z(n) + Γ v_sd(n),     f_s(n) = C z(n),  C = [K  B  0].

Its transfer function ``C (zI − Φ)⁻¹ Γ = (γ1 z² + γ2 z + γ3) / (z³ + β1 z² + β2 z + β3)``
is the ARX model of eq. (9) with θ = [β1 β2 β3 γ1 γ2 γ3]::

    β1 = −tr Φ,  β2 = Σ principal 2×2 minors of Φ,  β3 = −det Φ     (characteristic polynomial)
    γ1 = h1,  γ2 = h2 + β1 h1,  γ3 = h3 + β1 h2 + β2 h1,  h_k = C Φ^(k−1) Γ   (Markov parameters)

so that ``f_s(n) = ψ(n)ᵀ θ`` with the regressor of :mod:`tdpc_net.controllers.estimator`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .controllers import catalog
from .discretise import expm_rounded
from .environment import from_config as environment_model

if TYPE_CHECKING:
    from .scenario import Scenario

#: the estimator's θ in the master's records, in the order of θ_true
THETA_FIELDS = ("th_b1", "th_b2", "th_b3", "th_g1", "th_g2", "th_g3")


def true_theta(*, mass_kg: float, Kp: float, Ki: float, K: float, B: float,
               dt_s: float) -> tuple[float, ...]:
    """θ = [β1 β2 β3 γ1 γ2 γ3] of the exact ZOH model of slave + spring–damper at ΔT."""
    m = mass_kg
    # [x_s, v_s, ξ, v_sd]: the slave plant's matrix without the energy row
    A = [[0.0, 1.0, 0.0, 0.0],
         [-K / m, -(Kp + B) / m, Ki / m, Kp / m],
         [0.0, -1.0, 0.0, 1.0],
         [0.0, 0.0, 0.0, 0.0]]
    E = np.array(expm_rounded(A, dt_s))
    Phi, Gamma = E[:3, :3], E[:3, 3]
    C = np.array([K, B, 0.0])
    b1 = -np.trace(Phi)
    b2 = (Phi[0, 0] * Phi[1, 1] - Phi[0, 1] * Phi[1, 0] + Phi[0, 0] * Phi[2, 2] - Phi[0, 2] * Phi[2, 0]
          + Phi[1, 1] * Phi[2, 2] - Phi[1, 2] * Phi[2, 1])
    b3 = -np.linalg.det(Phi)
    h1 = C @ Gamma
    h2 = C @ Phi @ Gamma
    h3 = C @ Phi @ Phi @ Gamma
    return tuple(float(v) for v in (b1, b2, b3, h1, h2 + b1 * h1, h3 + b1 * h2 + b2 * h1))


def has_true_model(scenario: "Scenario") -> bool:
    """Whether a run of ``scenario`` has θ_true to judge θ by: a linear environment and an estimator."""
    return catalog.info(scenario.controller.name).predicts and environment_model(scenario.environment).linear


def scenario_theta(scenario: "Scenario", K: float) -> tuple[float, ...]:
    """θ_true of the scenario's slave and environment at stiffness ``K`` and its ΔT."""
    sl = scenario.slave
    return true_theta(mass_kg=sl.mass_kg, Kp=sl.Kp, Ki=sl.Ki, K=K, B=scenario.environment.B,
                      dt_s=scenario.timing.dt_s)


def rel_error(theta: Sequence[float], theta_true: Sequence[float]) -> float:
    """‖θ − θ_true‖ / ‖θ_true‖ (Euclidean norms); NaN when θ_true is all zero."""
    d = math.sqrt(sum((a - b) ** 2 for a, b in zip(theta, theta_true)))
    norm = math.sqrt(sum(b * b for b in theta_true))
    return d / norm if norm > 0.0 else math.nan
