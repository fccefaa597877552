import pytest

from tdpc_net.delay import ConstantDelay, DelayLine


def test_constant_delay_delivers_exactly_when_due():
    line = DelayLine(ConstantDelay(0.2))
    line.send("a", 0)
    line.send("b", 10_000_000)
    assert line.deliver(199_999_999) == []
    assert line.deliver(200_000_000) == ["a"]
    assert line.deliver(210_000_000) == ["b"]
    assert (line.n_sent, line.n_delivered, line.n_dropped, len(line)) == (2, 2, 0, 0)


def test_any_model_drops_duplicates_and_reorders():
    class Model:
        def __init__(self):
            self.plan = [(), ((5, 0), (7, 0)), ((1, 0),), ((2, 99),)]

        def sample(self, stamp_ns):
            return self.plan.pop(0)

    line = DelayLine(Model())
    for i, msg in enumerate("xyzw"):
        line.send(msg, i)
    # x dropped; y at 6 and 8; z at 3: delivered in due order; w corrupted: invalid
    assert line.deliver(100) == ["z", "y", "y"]
    assert (line.n_sent, line.n_dropped, line.n_duplicated, line.n_invalid, line.n_delivered) == (4, 1, 1, 1, 3)


def test_negative_delay_is_rejected():
    with pytest.raises(ValueError, match="delay must be >= 0 s, got -0.1"):
        ConstantDelay(-0.1)
