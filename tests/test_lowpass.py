import math

import pytest

from tdpc_net.controllers.lowpass import FirstOrderLowPass


@pytest.mark.parametrize("fc, dt", [(10.0, 0.01), (10.0, 0.001), (1.0, 0.01)])
def test_step_response_is_the_exact_first_order_lag(fc, dt):
    lp = FirstOrderLowPass(fc, dt)
    for n in range(1, 60):
        y = lp.step(1.0)
        assert y == pytest.approx(1.0 - math.exp(-2 * math.pi * fc * n * dt), rel=1e-12)


def test_infinite_cutoff_passes_through():
    lp = FirstOrderLowPass(math.inf, 0.01)
    assert [lp.step(u) for u in (1.0, -2.0, 0.5)] == [1.0, -2.0, 0.5]
