"""Typed columns follow from the records' declarations."""

import numpy as np
import pytest

from tdpc_net import columns
from tdpc_net.master import MasterTick
from tdpc_net.slave import SlaveTick


def test_integer_and_boolean_columns_are_the_declared_ones():
    assert columns.INT_FIELDS == {"n", "m", "horizon", "case", "W_true_n", "applied_n", "seq"}
    assert columns.BOOL_FIELDS == {"clipped", "guarded", "missed", "skipped", "safe", "corrupt", "contact"}
    assert columns.KINDS["W_J"] is float and columns.KINDS["safe"] is bool


def test_typed_columns_restore_the_types():
    table = np.array([[3.0, 1.0, 0.25], [4.0, 0.0, -1.5]])
    cols = columns.typed_columns(table, ["n", "safe", "W_J"])
    assert cols["n"].dtype == np.int64 and cols["n"].tolist() == [3, 4]
    assert cols["safe"].dtype == bool and cols["safe"].tolist() == [True, False]
    assert cols["W_J"].tolist() == [0.25, -1.5]


def test_a_field_declared_with_two_types_is_refused():
    from typing import NamedTuple

    class Other(NamedTuple):
        n: float

    with pytest.raises(TypeError, match="n is int in one record, float in another"):
        columns._kinds(MasterTick, SlaveTick, Other)
