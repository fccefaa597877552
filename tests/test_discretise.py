"""The plants' exact ZOH map: exp(A·ΔT) correctly rounded, against closed forms."""

import math
from decimal import Decimal

import numpy as np
from scipy.linalg import expm

from tdpc_net.discretise import expm_rounded


def test_a_rotation_is_cos_and_sin_to_the_last_bit():
    w, dt = 2.0 * math.pi * 2.0, 0.01
    E = expm_rounded([[0.0, w], [-w, 0.0]], dt)
    c, s = math.cos(w * dt), math.sin(w * dt)
    assert E == ((c, s), (-s, c))


def test_a_double_integrator_and_a_decay_in_closed_form():
    assert expm_rounded([[0.0, 1.0], [0.0, 0.0]], 0.01) == ((1.0, 0.01), (0.0, 1.0))
    a, dt = -3.0, 0.001
    assert expm_rounded([[a]], dt) == ((float(Decimal(a * dt).exp()),),)


def test_a_stiff_matrix_needs_scaling_and_agrees_with_scipy_to_rounding():
    A = np.array([[0.0, 1.0, 0.0], [-400.0, -12.0, 35.0], [0.0, -1.0, 0.0]])
    E = np.array(expm_rounded(A, 0.05))            # ‖A·ΔT‖ ≈ 22: five halvings
    np.testing.assert_allclose(E, expm(A * 0.05), rtol=1e-12, atol=1e-15)


def test_every_entry_is_a_float64_and_a_zero_matrix_is_the_identity():
    E = expm_rounded([[0.0] * 3] * 3, 0.01)
    assert E == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    assert all(type(x) is float for row in E for x in row)
