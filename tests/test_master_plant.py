import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tdpc_net.master_plant import MasterPlant
from tdpc_net.scenario import MasterConfig, OperatorConfig


def reference(op: OperatorConfig, m_kg: float, dt: float, forces: list[float]):
    """Tight-tolerance ODE solution with ∫ f_m v_m dt as an extra state."""
    a, w = op.amplitude_mps, 2 * math.pi * op.frequency_hz
    z = np.zeros(3)  # x, v, E
    out = []
    for n, f in enumerate(forces):
        def rhs(t, z):
            x, v, _ = z
            f_h = op.B_h * (a * math.sin(w * t) - v) + op.K_h * (a / w * (1 - math.cos(w * t)) - x)
            return [v, (f_h - f) / m_kg, f * v]
        sol = solve_ivp(rhs, (n * dt, (n + 1) * dt), z, rtol=1e-12, atol=1e-14, method="DOP853")
        z = sol.y[:, -1]
        out.append(z.copy())
    return np.array(out)


@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_exact_discretisation_matches_ode(dt):
    op, ms = OperatorConfig(), MasterConfig()
    rng = np.random.default_rng(1)
    forces = list(rng.normal(0, 0.3, 60))
    ref = reference(op, ms.mass_kg, dt, forces)
    p = MasterPlant(op, ms, dt)
    got = []
    for n, f in enumerate(forces):
        p.sample(n * dt)
        p.advance(f)
        got.append((p.x_m, p.v_m, p.E_m_cont_J))
    np.testing.assert_allclose(np.array(got), ref, rtol=1e-8, atol=1e-12)


def test_free_device_under_constant_force_is_closed_form():
    # no hand (B_h = K_h = 0): x = f t²/(2m) backwards, energy ∫ f v dt = f·Δx
    op = OperatorConfig(B_h=0.0, K_h=0.0)
    p = MasterPlant(op, MasterConfig(mass_kg=0.2), 0.01)
    for n in range(100):
        p.sample(n * 0.01)
        p.advance(0.5)
    t = 1.0
    assert p.v_m == pytest.approx(-0.5 / 0.2 * t, rel=1e-12)
    assert p.x_m == pytest.approx(-0.5 * t**2 / (2 * 0.2), rel=1e-12)
    assert p.E_m_cont_J == pytest.approx(0.5 * p.x_m, rel=1e-12)


def test_command_is_the_sine_and_its_integral():
    p = MasterPlant(OperatorConfig(), MasterConfig(), 0.01)
    _, _, v, x, f_h = p.sample(0.125)  # a quarter period of 2 Hz
    assert v == pytest.approx(0.24)
    assert x == pytest.approx(0.24 / (4 * math.pi))
    assert f_h == pytest.approx(0.6 * v + 10.0 * x)   # device at rest
