"""Random-walk Kalman estimator of the slave + environment ARX model (Section III-A).

The parameter vector θ = [β1 β2 β3 γ1 γ2 γ3] of eq. (8) is modelled as a random
walk, eqs. (12)–(15), observed through the ARX regression of eq. (9)::

    f_s(j) = ψ(j)ᵀ θ + e(j),   ψ(j) = [−f_s(j−1) −f_s(j−2) −f_s(j−3) v_sd(j−1) v_sd(j−2) v_sd(j−3)]

and updated, eqs. (7), (16), (17)::

    L(j)  = P ψ / (R2 + ψᵀ P ψ)                                   (16)
    θ(j)  = θ(j−1) + L(j) [f_s(j) − ψᵀ θ(j−1)]                    (7)
    P(j)  = P − P ψ ψᵀ P / (R2 + ψᵀ P ψ) + R1                     (17)

The regressor is the synchronised pair of eq. (18) with the v_sd the slave
*actually applied* (DESIGN §1.3), not v_m shifted by the nominal delay (19).
"""

from __future__ import annotations

import numpy as np


class RandomWalkKalman:
    """Kalman filter for a random-walk parameter vector with a scalar measurement.

    Parameters
    ----------
    theta0 : initial θ (length 6 for the paper's ARX(3,3)).
    P0 : initial covariance, a scalar times I.
    R1 : random-walk covariance, a scalar times I.
    R2 : measurement-noise variance.
    """

    def __init__(self, theta0, P0: float, R1: float, R2: float):
        self.theta = np.array(theta0, dtype=float)
        dim = self.theta.size
        self.P = np.eye(dim) * P0
        self.R1 = np.eye(dim) * R1
        self.R2 = float(R2)
        self._Ppsi = np.empty(dim)
        self._outer = np.empty((dim, dim))
        self.n_updates = 0

    def predict(self, psi: np.ndarray) -> float:
        """One-step prediction ψᵀθ."""
        return float(psi @ self.theta)

    def update(self, psi: np.ndarray, y: float) -> float:
        """Fold in one measurement ``y`` with regressor ``psi``; return the innovation."""
        Ppsi = np.dot(self.P, psi, out=self._Ppsi)
        den = self.R2 + float(psi @ Ppsi)                    # R2 + ψᵀPψ
        innovation = y - float(psi @ self.theta)             # f_s − ψᵀθ(j−1)
        self.theta += Ppsi * (innovation / den)              # (7) with L = Pψ/den (16)
        np.multiply.outer(Ppsi, Ppsi * (1.0 / den), out=self._outer)
        self.P -= self._outer                                # (17) rank-one downdate
        self.P += self.R1                                    # (17) random walk
        self.n_updates += 1
        return innovation
