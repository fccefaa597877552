import numpy as np
import pytest

from tdpc_net.history import SlotHistory, next_pow2


def test_window_is_contiguous_across_the_wrap():
    h = SlotHistory(8)
    for j in range(-3, 30):
        h[j] = float(j)
    np.testing.assert_array_equal(h.window(23, 7), np.arange(23.0, 30.0))
    np.testing.assert_array_equal(h.window(22, 8), np.arange(22.0, 30.0))
    assert h[29] == 29.0 and h[22] == 22.0


def test_negative_slots_and_defaults():
    h = SlotHistory(16)
    assert h[-1] == 0.0 and h[5] == 0.0
    h[-2] = 4.0
    assert h[-2] == 4.0


def test_bad_capacity_and_window():
    with pytest.raises(ValueError, match="power of two"):
        SlotHistory(100)
    with pytest.raises(ValueError, match="exceeds history capacity 8"):
        SlotHistory(8).window(0, 9)
    assert next_pow2(4096) == 4096 and next_pow2(4097) == 8192 and next_pow2(1) == 8
