"""The slave's sensors: quantization, the encoder's differencing, and the noise's statistics."""

import math

import numpy as np
import pytest

from tdpc_net.scenario import SensorConfig
from tdpc_net.sensor import Sensor


def sensor(**kw) -> Sensor:
    cfg = dict(force_noise_std_N=0.0, force_quantum_N=0.0, position_quantum_m=0.0, seed=0, dt_s=0.01)
    return Sensor(**{**cfg, **kw})


def test_the_default_sensor_is_perfect_to_the_bit():
    s = Sensor.from_config(SensorConfig(), 0.01)
    assert s.perfect
    for f, x, v in [(0.1 + 0.2, -1e-300, -0.0), (math.pi, 1.0 / 3.0, 2.0 ** -1074)]:
        got = s.measure(f, x, v)
        assert [a.hex() for a in got] == [b.hex() for b in (f, x, v)]


def test_force_quantization_rounds_to_the_nearest_count():
    s = sensor(force_quantum_N=0.01)
    assert [s.force_N(f) for f in (0.0149, 0.0151, -0.0049, -0.0051, 1.0)] == pytest.approx(
        [0.01, 0.02, 0.0, -0.01, 1.0], abs=1e-15)


def test_the_encoder_quantizes_and_its_velocity_is_the_difference_of_counts():
    s = sensor(position_quantum_m=1e-5, dt_s=0.001)
    xs = [0.0, 0.000004, 0.000006, 0.0000249, 0.0000251]
    out = [s.encoder(x, 123.0) for x in xs]                  # the true velocity is not used
    counts = [0.0, 0.0, 1e-5, 2e-5, 3e-5]
    assert [x for x, _ in out] == pytest.approx(counts, abs=1e-18)
    assert [v for _, v in out] == pytest.approx([0.0, 0.0, 0.01, 0.01, 0.01], abs=1e-12)


def test_the_noise_has_its_mean_and_standard_deviation_within_three_sigma():
    n, sigma = 100_000, 0.005
    s = sensor(force_noise_std_N=sigma, seed=7)
    w = np.array([s.force_N(0.25) for _ in range(n)]) - 0.25
    assert abs(w.mean()) < 3 * sigma / math.sqrt(n)
    # the sample std of n normals has standard error σ/√(2n)
    assert abs(w.std(ddof=1) - sigma) < 3 * sigma / math.sqrt(2 * n)
    # and it is white: the lag-one correlation within 3/√n of 0
    assert abs(np.corrcoef(w[:-1], w[1:])[0, 1]) < 3 / math.sqrt(n)


def test_the_noise_is_reproducible_by_seed_and_differs_between_seeds():
    def draws(seed: int) -> list[float]:
        s = sensor(force_noise_std_N=0.01, seed=seed)
        return [s.force_N(0.0) for _ in range(5000)]        # across the generator's blocks
    assert draws(3) == draws(3) and draws(3) != draws(4)


def test_noise_then_quantization():
    s = sensor(force_noise_std_N=0.002, force_quantum_N=0.01, seed=1)
    got = np.array([s.force_N(0.5) for _ in range(2000)])
    assert np.allclose(got / 0.01, np.round(got / 0.01), atol=1e-9)     # every value a count
    assert abs(got.mean() - 0.5) < 0.001 and got.std() > 0.0
