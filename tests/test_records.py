"""Record builders: fields set by name, reset to their defaults, frozen into the NamedTuple."""

from typing import NamedTuple

import pytest

from tdpc_net.records import builder


class Tick(NamedTuple):
    n: int
    x: float
    flag: bool


def test_a_builder_freezes_what_was_set_by_name_and_resets_its_defaults():
    B = builder(Tick, defaults={"x": 0.0, "flag": False})
    b = B()
    b.reset()
    b.n = 3
    assert b.freeze() == Tick(n=3, x=0.0, flag=False) and type(b.freeze()) is Tick
    b.x, b.flag = -0.0, True
    assert b.freeze() == Tick(3, -0.0, True)
    b.reset()
    assert (b.n, b.x, b.flag) == (3, 0.0, False)          # only the defaulted fields reset


def test_a_field_never_set_is_an_error_and_so_is_an_unknown_default():
    B = builder(Tick, defaults={})
    with pytest.raises(AttributeError):
        B().freeze()
    with pytest.raises(AttributeError):
        B().y = 1.0                                         # slots: no field of another name
    with pytest.raises(ValueError, match="Tick has no field 'y'"):
        builder(Tick, defaults={"y": 0.0})
