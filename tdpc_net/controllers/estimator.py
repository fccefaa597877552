"""Random-walk Kalman estimator of the slave + environment ARX model (Section III-A).

The parameter vector θ = [β1 β2 β3 γ1 γ2 γ3] of eq. (8) is modelled as a random
walk, eqs. (12)–(15), observed through the ARX regression of eq. (9)::

    f_s(j) = ψ(j)ᵀ θ + e(j),   ψ(j) = [−f_s(j−1) −f_s(j−2) −f_s(j−3) v_sd(j−1) v_sd(j−2) v_sd(j−3)]

and updated, eqs. (7), (16), (17)::

    L(j)  = P ψ / (R2 + ψᵀ P ψ)                                   (16)
    θ(j)  = θ(j−1) + L(j) [f_s(j) − ψᵀ θ(j−1)]                    (7)
    P(j)  = P − P ψ ψᵀ P / (R2 + ψᵀ P ψ) + R1                     (17)

The regressor is the synchronised pair of eq. (18) with the v_sd the slave
*actually applied* (docs/design.md §1.3), not v_m shifted by the nominal delay (19).
"""

from __future__ import annotations

import numpy as np

DIM = 6
#: (row, column) of the upper triangle of P, in the order it is stored
_UPPER = tuple((i, j) for i in range(DIM) for j in range(i, DIM))


class RandomWalkKalman:
    """Kalman filter for the six ARX parameters with a scalar measurement.

    Parameters
    ----------
    theta0 : initial θ = [β1 β2 β3 γ1 γ2 γ3].
    P0 : initial covariance, a scalar times I.
    R1 : random-walk covariance, a scalar times I.
    R2 : measurement-noise variance.

    Notes
    -----
    At a 1 kHz tick the cost of a 6×6 update is call overhead, not arithmetic:
    numpy spends ~0.5 µs per call and an update needs six of them.  So the
    update is written out on Python floats: P is symmetric and stored as its 21
    upper-triangle entries, and eqs. (7), (16), (17) are unrolled below.  The
    test suite checks it against the matrix form.
    """

    def __init__(self, theta0, P0: float, R1: float, R2: float):
        theta0 = tuple(float(t) for t in theta0)
        if len(theta0) != DIM:
            raise ValueError(f"theta0 must have {DIM} entries, got {len(theta0)}")
        self.theta: tuple[float, ...] = theta0
        self._P = tuple(float(P0) if i == j else 0.0 for i, j in _UPPER)
        self.R1 = float(R1)
        self.R2 = float(R2)
        self.n_updates = 0

    @property
    def P(self) -> np.ndarray:
        """The covariance as a 6×6 array (a copy)."""
        P = np.empty((DIM, DIM))
        for (i, j), p in zip(_UPPER, self._P):
            P[i, j] = P[j, i] = p
        return P

    def predict(self, psi) -> float:
        """One-step prediction ψᵀθ."""
        return sum(s * t for s, t in zip(psi, self.theta))

    def update(self, psi, y: float) -> float:
        """Fold in one measurement ``y`` with regressor ``psi``; return the innovation."""
        (p00, p01, p02, p03, p04, p05, p11, p12, p13, p14, p15, p22, p23, p24, p25, p33,
         p34, p35, p44, p45, p55) = self._P
        s0, s1, s2, s3, s4, s5 = psi
        t0, t1, t2, t3, t4, t5 = self.theta
        # Pψ
        q0 = p00 * s0 + p01 * s1 + p02 * s2 + p03 * s3 + p04 * s4 + p05 * s5
        q1 = p01 * s0 + p11 * s1 + p12 * s2 + p13 * s3 + p14 * s4 + p15 * s5
        q2 = p02 * s0 + p12 * s1 + p22 * s2 + p23 * s3 + p24 * s4 + p25 * s5
        q3 = p03 * s0 + p13 * s1 + p23 * s2 + p33 * s3 + p34 * s4 + p35 * s5
        q4 = p04 * s0 + p14 * s1 + p24 * s2 + p34 * s3 + p44 * s4 + p45 * s5
        q5 = p05 * s0 + p15 * s1 + p25 * s2 + p35 * s3 + p45 * s4 + p55 * s5
        den = self.R2 + s0 * q0 + s1 * q1 + s2 * q2 + s3 * q3 + s4 * q4 + s5 * q5  # R2 + ψᵀPψ
        innovation = y - (s0 * t0 + s1 * t1 + s2 * t2 + s3 * t3 + s4 * t4 + s5 * t5)
        inv = 1.0 / den
        g0, g1, g2, g3, g4, g5 = q0 * inv, q1 * inv, q2 * inv, q3 * inv, q4 * inv, q5 * inv  # L (16)
        k = innovation
        self.theta = (t0 + g0 * k, t1 + g1 * k, t2 + g2 * k,  # (7)
                       t3 + g3 * k, t4 + g4 * k, t5 + g5 * k)
        r1 = self.R1
        self._P = (p00 - q0 * g0 + r1, p01 - q0 * g1, p02 - q0 * g2, p03 - q0 * g3,
                   p04 - q0 * g4, p05 - q0 * g5, p11 - q1 * g1 + r1, p12 - q1 * g2,
                   p13 - q1 * g3, p14 - q1 * g4, p15 - q1 * g5, p22 - q2 * g2 + r1,
                   p23 - q2 * g3, p24 - q2 * g4, p25 - q2 * g5, p33 - q3 * g3 + r1,
                   p34 - q3 * g4, p35 - q3 * g5, p44 - q4 * g4 + r1, p45 - q4 * g5,
                   p55 - q5 * g5 + r1)  # (17)
        self.n_updates += 1
        return innovation
