import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tdpc_net.scenario import EnvironmentConfig, SlaveConfig
from tdpc_net.slave_plant import SlavePlant


def reference(sl: SlaveConfig, env: EnvironmentConfig, dt: float, commands):
    z = np.zeros(4)  # x, v, ξ, E
    out = []
    for u in commands:
        def rhs(t, z):
            x, v, xi, _ = z
            f_s = env.K * x + env.B * v
            return [v, (sl.Kp * (u - v) + sl.Ki * xi - f_s) / sl.mass_kg, u - v, f_s * u]
        z = solve_ivp(rhs, (0, dt), z, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
        out.append(z.copy())
    return np.array(out)


@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_exact_discretisation_matches_ode(dt):
    sl, env = SlaveConfig(), EnvironmentConfig()
    commands = list(np.random.default_rng(2).normal(0, 0.2, 60))
    ref = reference(sl, env, dt, commands)
    p = SlavePlant(sl, env, dt)
    got = []
    for u in commands:
        p.advance(u)
        got.append((p.x_s, p.v_s, p.xi, p.E_s_cont_J))
    np.testing.assert_allclose(np.array(got), ref, rtol=1e-8, atol=1e-12)


def test_constant_command_against_the_spring_closed_form():
    # the spring force grows as a ramp, so the PI loop keeps a constant velocity
    # error: Ki·e = K·v_s, i.e. v_s → v_sd·Ki/(Ki + K)
    p = SlavePlant(SlaveConfig(), EnvironmentConfig(), 0.01)
    for _ in range(500):
        p.advance(0.1)
    assert p.v_s == pytest.approx(0.1 * 300.0 / 305.0, rel=1e-9)
    assert p.f_s_N == pytest.approx(5.0 * p.x_s + 0.5 * p.v_s)


def test_sampled_model_is_exactly_arx_3_3():
    # the plant's sampled map v_sd → f_s is an exact ARX(3,3), the order of eq. (9):
    # a least-squares fit of its own samples leaves nothing; ARX(2,2) does not fit
    p = SlavePlant(SlaveConfig(), EnvironmentConfig(), 0.01)
    u = np.random.default_rng(5).normal(0, 0.2, 300)
    f = []
    for uk in u:
        f.append(p.f_s_N)
        p.advance(uk)
    f = np.array(f)

    def residual(order):
        rows = [np.r_[-f[j - order:j][::-1], u[j - order:j][::-1]] for j in range(order, len(f))]
        A, y = np.array(rows), f[order:]
        theta, *_ = np.linalg.lstsq(A, y, rcond=None)
        return np.max(np.abs(A @ theta - y)), theta
    r3, theta = residual(3)
    r2, _ = residual(2)
    assert r3 < 1e-12 * np.max(np.abs(f)) and r2 > 1e-4 * np.max(np.abs(f))
    # one pole at z = 1: position integrates the commanded velocity, so 1 + Σβ_i = 0
    assert 1 + theta[:3].sum() == pytest.approx(0.0, abs=1e-9)


def contact_reference(sl: SlaveConfig, force, dt: float, commands):
    """Tight-tolerance ODE with an event at the contact surface, ∫ f_s v_sd dt as a state."""
    z = np.zeros(4)
    out = []
    for u in commands:
        def rhs(t, z):
            x, v, xi, _ = z
            f_s = force(x, v)
            return [v, (sl.Kp * (u - v) + sl.Ki * xi - f_s) / sl.mass_kg, u - v, f_s * u]
        z = solve_ivp(rhs, (0, dt), z, rtol=1e-12, atol=1e-14, method="DOP853", max_step=dt / 20).y[:, -1]
        out.append(z.copy())
    return np.array(out)


@pytest.mark.parametrize("dt", [0.01, 0.001])
@pytest.mark.parametrize("model", ["wall", "hunt-crossley"])
def test_a_contact_plant_meets_the_ode_through_contact_onset_and_loss(dt, model):
    from tdpc_net.environment import from_config
    from tdpc_net.slave_plant import ContactSlavePlant, slave_plant
    sl = SlaveConfig()
    env = EnvironmentConfig(model=model, K=2000.0, B=5.0, wall_x_m=0.005, exponent=1.5, damping_s_per_m=0.3)
    n = round(0.4 / dt)
    t = np.arange(n) * dt
    commands = list(0.1 * np.sin(2 * np.pi * 2.0 * t))       # into the wall and back out, twice
    p = slave_plant(sl, env, dt)
    assert isinstance(p, ContactSlavePlant)
    got, contact = [], []
    for u in commands:
        p.advance(u)
        got.append((p.x_s, p.v_s, p.xi, p.E_s_cont_J))
        contact.append(p.in_contact)
    assert any(contact) and not all(contact)                  # it touched, and left
    ref = contact_reference(sl, from_config(env).force_N, dt, commands)
    # a sub-step that crosses the surface is split there: Runge–Kutta keeps its order
    np.testing.assert_allclose(np.array(got), ref, rtol=1e-7, atol=5e-9)


def test_a_stiffness_change_continues_as_a_fresh_plant_at_the_new_K_would():
    sl, dt = SlaveConfig(), 0.01
    p = SlavePlant(sl, EnvironmentConfig(), dt)
    for _ in range(30):
        p.advance(0.1)
    p.set_K(50.0)
    assert p.f_s_N == 50.0 * p.x_s + 0.5 * p.v_s            # the force steps with K
    q = SlavePlant(sl, EnvironmentConfig(K=50.0), dt)
    q.x_s, q.v_s, q.xi = p.x_s, p.v_s, p.xi
    for _ in range(30):
        p.advance(-0.05)
        q.advance(-0.05)
    assert (p.x_s, p.v_s, p.xi) == (q.x_s, q.v_s, q.xi)
