"""The slave's sensors: a force sensor with noise and quantization, a position encoder (docs/design.md §3.15).

What the slave *measures* is what it sends and what the controllers act on;
the plant's true force and state stay the physics (energies, the metrics)::

    f_meas(n) = q_f · round((f_s(n) + σ_f w(n)) / q_f),   w(n) ~ N(0, 1) i.i.d.
    x_meas(n) = q_x · round(x_s(n) / q_x)
    v_meas(n) = (x_meas(n) − x_meas(n−1)) / ΔT           (the encoder's velocity, by differencing)

with ``σ_f = force_noise_std_N``, ``q_f = force_quantum_N``, ``q_x =
position_quantum_m``; a zero switches that part off (the true value passes
through unchanged, to the bit), so the default sensor is perfect.  The noise
is drawn from ``numpy.random.default_rng(seed)``, one draw per tick: a run is
reproducible by its seed.  The slave's velocity loop is the arm's drive and
acts on the true velocity (docs/design.md §3.15); the encoder's velocity is
what the slave reports.
"""

from __future__ import annotations

import numpy as np

#: normal draws taken from the generator at a time (one per tick is used)
_BLOCK = 4096


class Sensor:
    """Turn the plant's true ``(f_s, x_s, v_s)`` at a tick into what the slave measures.

    Parameters
    ----------
    force_noise_std_N, force_quantum_N, position_quantum_m : see the module docstring (0: off).
    seed : of the noise generator.
    dt_s : ΔT, for the encoder's differencing.
    """

    def __init__(self, *, force_noise_std_N: float, force_quantum_N: float, position_quantum_m: float,
                 seed: int, dt_s: float):
        self.sigma_N, self.q_f_N, self.q_x_m, self.dt_s = force_noise_std_N, force_quantum_N, position_quantum_m, dt_s
        self._rng = np.random.default_rng(seed)
        self._draws: list[float] = []
        self._x_prev_m: float | None = None
        #: nothing to do: the measurement is the truth (the paper's sensors)
        self.perfect = force_noise_std_N == 0.0 and force_quantum_N == 0.0 and position_quantum_m == 0.0

    @classmethod
    def from_config(cls, cfg, dt_s: float) -> "Sensor":
        """From a ``[sensor]`` section (:class:`tdpc_net.scenario.SensorConfig`)."""
        return cls(force_noise_std_N=cfg.force_noise_std_N, force_quantum_N=cfg.force_quantum_N,
                   position_quantum_m=cfg.position_quantum_m, seed=cfg.seed, dt_s=dt_s)

    def _normal(self) -> float:
        if not self._draws:
            self._draws = self._rng.standard_normal(_BLOCK).tolist()[::-1]
        return self._draws.pop()

    def force_N(self, f_true_N: float) -> float:
        """One tick's force measurement (draws one noise sample when the noise is on)."""
        f = f_true_N
        if self.sigma_N > 0.0:
            f = f + self.sigma_N * self._normal()
        if self.q_f_N > 0.0:
            f = self.q_f_N * round(f / self.q_f_N)
        return f

    def encoder(self, x_true_m: float, v_true_mps: float) -> tuple[float, float]:
        """One tick's (position, velocity); the first tick's velocity differences against itself (0)."""
        if self.q_x_m == 0.0:
            return x_true_m, v_true_mps
        x = self.q_x_m * round(x_true_m / self.q_x_m)
        prev = x if self._x_prev_m is None else self._x_prev_m
        self._x_prev_m = x
        return x, (x - prev) / self.dt_s

    def impulse_Ns(self, impulse_true_Ns: float, f_prev_N: float, f_N: float) -> float:
        """The force's integral over the last tick, ``∫ f_s dt``, as the slave knows it.

        A perfect sensor is read by the arm's drive at its own rate, faster than the
        tick, and gives the integral itself; a sensor of this model (noise, quantum)
        is read once per tick, and the integral is the trapezoid of its samples
        ``f_prev_N`` and ``f_N`` at the tick's two ends (docs/design.md §3.14).
        """
        if self.perfect:
            return impulse_true_Ns
        return 0.5 * self.dt_s * (f_prev_N + f_N)

    def measure(self, f_true_N: float, x_true_m: float, v_true_mps: float) -> tuple[float, float, float]:
        """What the slave measures at one tick, ``(f_s, x_s, v_s)``: call once per tick, in tick order."""
        if self.perfect:
            return f_true_N, x_true_m, v_true_mps
        x, v = self.encoder(x_true_m, v_true_mps)
        return self.force_N(f_true_N), x, v
