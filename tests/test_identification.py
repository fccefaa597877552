"""θ_true: the exact ARX model of slave + spring–damper, against the plant and scipy's ZOH."""

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete

from tdpc_net.identification import rel_error, true_theta
from tdpc_net.scenario import EnvironmentConfig, SlaveConfig
from tdpc_net.slave_plant import SlavePlant

PAPER = dict(mass_kg=0.5, Kp=30.0, Ki=300.0, K=5.0, B=0.5)


@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_the_true_model_predicts_the_exact_plant_one_step_ahead(dt):
    theta = true_theta(**PAPER, dt_s=dt)
    p = SlavePlant(SlaveConfig(), EnvironmentConfig(), dt)
    rng = np.random.default_rng(2)
    f, v = [], []
    for _ in range(400):
        f.append(p.f_s_N)
        v.append(float(rng.normal(0.0, 0.2)))
        p.advance(v[-1])
    f, v = np.array(f), np.array(v)
    psi = np.column_stack([-f[2:-1], -f[1:-2], -f[:-3], v[2:-1], v[1:-2], v[:-3]])   # ψ(j), eq. (9)
    np.testing.assert_allclose(psi @ np.array(theta), f[3:], rtol=0, atol=1e-9 * np.max(np.abs(f)))


@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_the_true_model_is_scipy_s_zoh_of_the_transfer_function(dt):
    m, kp, ki, K, B = PAPER.values()
    # f/v_sd = (B s + K)(Kp s + Ki) / (s (m s² + (Kp + B) s + Ki + K))
    num = np.polymul([B, K], [kp, ki])
    den = np.polymul([1.0, 0.0], [m, kp + B, ki + K])
    numd, dend, _ = cont2discrete((num, den), dt, method="zoh")
    numd, dend = np.ravel(numd) / dend[0], np.asarray(dend) / dend[0]
    expected = [*dend[1:], *numd[1:]]
    assert numd[0] == pytest.approx(0.0, abs=1e-12)        # strictly causal
    np.testing.assert_allclose(true_theta(**PAPER, dt_s=dt), expected, rtol=1e-7, atol=1e-10)


def test_the_issue_s_figures_at_1_ms():
    theta = true_theta(**PAPER, dt_s=0.001)
    np.testing.assert_allclose(theta, [-2.940, 2.881, -0.941, 0.029, -0.058, 0.029], atol=6e-4)
    assert sum(theta[:3]) == pytest.approx(-1.0, abs=1e-12)   # a pole at z = 1: the slave's position


def test_relative_error_is_the_ratio_of_norms():
    assert rel_error([1.0, 2.0, 2.0], [0.0, 0.0, 3.0]) == pytest.approx(math.sqrt(1 + 4 + 1) / 3)
    assert rel_error([1.0, 2.0], [1.0, 2.0]) == 0.0
    assert math.isnan(rel_error([1.0], [0.0]))
