import numpy as np
import pytest

from tdpc_net.controllers.estimator import RandomWalkKalman

THETA_TRUE = np.array([-2.2, 1.57, -0.36, 0.5, -0.3, 0.1])  # poles 0.9, 0.8, 0.5


def arx_data(theta, n, seed=0):
    rng = np.random.default_rng(seed)
    v = rng.normal(0, 1, n)
    f = np.zeros(n)
    for j in range(3, n):
        f[j] = -theta[:3] @ f[j - 3:j][::-1] + theta[3:] @ v[j - 3:j][::-1]
    return f, v


def regressor(f, v, j):
    return np.array([-f[j - 1], -f[j - 2], -f[j - 3], v[j - 1], v[j - 2], v[j - 3]])


def test_one_update_equals_equations_16_17_and_7():
    kf = RandomWalkKalman([0.1, 0, 0, 0.2, 0, 0], P0=2.0, R1=1e-3, R2=0.5)
    psi, y = np.array([0.3, -0.1, 0.2, 1.0, 0.5, -0.4]), 0.7
    P, theta = 2.0 * np.eye(6), np.array([0.1, 0, 0, 0.2, 0, 0])
    den = 0.5 + psi @ P @ psi
    L = P @ psi / den                                        # (16)
    theta_ref = theta + L * (y - psi @ theta)                # (7)
    P_ref = P - np.outer(P @ psi, psi @ P) / den + 1e-3 * np.eye(6)   # (17)
    innovation = kf.update(tuple(psi), y)
    assert innovation == pytest.approx(y - psi @ theta)
    np.testing.assert_allclose(kf.theta, theta_ref, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(kf.P, P_ref, rtol=1e-14, atol=1e-15)


def test_hand_computed_scalar_case():
    # ψ = e1, P0 = 1, R2 = 1: L = [1/2, 0…], θ1 = y/2, P11 = 1 − 1/2 + R1
    kf = RandomWalkKalman([0.0] * 6, P0=1.0, R1=0.25, R2=1.0)
    kf.update((1.0, 0, 0, 0, 0, 0), 3.0)
    assert kf.theta[0] == pytest.approx(1.5)
    assert kf.P[0, 0] == pytest.approx(0.75)
    assert kf.P[1, 1] == pytest.approx(1.25)


@pytest.mark.parametrize("R1", [0.0, 1e-7])
def test_recovers_a_known_third_order_arx_from_noise_free_data(R1):
    f, v = arx_data(THETA_TRUE, 400)
    kf = RandomWalkKalman([0.0] * 6, P0=100.0, R1=R1, R2=1e-6)
    for j in range(3, len(f)):
        kf.update(tuple(regressor(f, v, j)), f[j])
    np.testing.assert_allclose(kf.theta, THETA_TRUE, atol=1e-6)
    assert kf.predict(regressor(f, v, 399)) == pytest.approx(f[399], abs=1e-6)


def test_covariance_stays_symmetric_positive():
    f, v = arx_data(THETA_TRUE, 300, seed=3)
    kf = RandomWalkKalman([0.0] * 6, P0=100.0, R1=1e-7, R2=1e-6)
    for j in range(3, len(f)):
        kf.update(tuple(regressor(f, v, j)), f[j])
    P = kf.P
    np.testing.assert_array_equal(P, P.T)
    assert np.all(np.linalg.eigvalsh(P) > 0)
