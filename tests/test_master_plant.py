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


@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_any_other_command_is_exact_for_its_first_order_hold(dt):
    """The held-command plant against the ODE driven by the same piecewise-linear v_cmd and x_cmd."""
    from tdpc_net.excitation import Multisine
    from tdpc_net.master_plant import HeldCommandMasterPlant, master_plant
    op, ms = OperatorConfig(), MasterConfig()
    ex = Multisine((1.0, 3.7), (0.2, 0.1))
    p = master_plant(op, ms, dt, ex)
    assert isinstance(p, HeldCommandMasterPlant)
    forces = list(np.random.default_rng(3).normal(0, 0.3, 60))
    z = np.zeros(3)
    for n, f in enumerate(forces):
        t0 = n * dt
        v0, v1 = ex.v_cmd_mps(t0), ex.v_cmd_mps(t0 + dt)
        x0, x1 = ex.x_cmd_m(t0), ex.x_cmd_m(t0 + dt)

        def rhs(t, z):
            s = (t - t0) / dt
            v_c, x_c = v0 + s * (v1 - v0), x0 + s * (x1 - x0)
            f_h = op.B_h * (v_c - z[1]) + op.K_h * (x_c - z[0])
            return [z[1], (f_h - f) / ms.mass_kg, f * z[1]]
        x, v, v_cmd, x_cmd, f_h = p.sample(t0)
        assert (v_cmd, x_cmd) == (v0, x0) and f_h == op.B_h * (v0 - v) + op.K_h * (x0 - x)
        p.advance(f)
        z = solve_ivp(rhs, (t0, t0 + dt), z, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
        np.testing.assert_allclose([p.x_m, p.v_m, p.E_m_cont_J], z, rtol=1e-8, atol=1e-12)


def test_the_held_command_tracks_the_continuous_one_to_second_order():
    """Against the ODE of the true multisine: the hold's error falls ~100× from 10 to 1 ms."""
    from tdpc_net.excitation import Multisine
    from tdpc_net.master_plant import master_plant
    op, ms = OperatorConfig(), MasterConfig()
    ex = Multisine((1.0, 3.7), (0.2, 0.1))

    def error(dt: float) -> float:
        p = master_plant(op, ms, dt, ex)
        for n in range(round(0.5 / dt)):
            p.sample(n * dt)
            p.advance(0.0)

        def rhs(t, z):
            f_h = op.B_h * (ex.v_cmd_mps(t) - z[1]) + op.K_h * (ex.x_cmd_m(t) - z[0])
            return [z[1], f_h / ms.mass_kg]
        ref = solve_ivp(rhs, (0, 0.5), [0.0, 0.0], rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
        return abs(p.v_m - ref[1])
    e10, e1 = error(0.01), error(0.001)
    assert e1 < e10 / 50 and e10 < 1e-3
