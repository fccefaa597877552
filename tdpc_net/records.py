"""Per-tick records built by name, fast: a mutable slotted builder frozen into the NamedTuple.

A keyword call with the 43 fields of :class:`tdpc_net.master.MasterTick` costs
CPython 3.11 ~2 µs more than a positional one (keywords are matched one by one
against the parameter names) — an eighth of a master tick.  A builder is set
field by field by name (a slot store each, ~10 ns) and frozen in one C call.
Like :func:`collections.namedtuple`, :func:`builder` generates its ``reset``
from the declaration.
"""

from __future__ import annotations

from operator import attrgetter
from typing import Any, Mapping


def builder(record: type, *, defaults: Mapping[str, Any]) -> type:
    """A mutable stand-in for the NamedTuple ``record``: its fields as slots.

    ``reset()`` sets the fields named in ``defaults`` to their values; ``freeze()``
    returns the ``record`` with every field's current value (a field never set
    raises ``AttributeError``).
    """
    fields: tuple[str, ...] = getattr(record, "_fields")       # a NamedTuple's
    unknown = set(defaults) - set(fields)
    if unknown:
        raise ValueError(f"{record.__name__} has no field {sorted(unknown)[0]!r}")
    ns: dict[str, Any] = {}
    values = [f"_d[{name!r}]" if type(v) not in (int, float, bool) or v != v or v in (float("inf"), -float("inf"))
              else repr(v) for name, v in defaults.items()]       # plain numbers as constants
    lines = [f"    self.{name} = {value}" for name, value in zip(defaults, values)] or ["    pass"]
    exec("def reset(self):\n" + "\n".join(lines) + "\n", {"_d": dict(defaults)}, ns)
    get, new = attrgetter(*fields), tuple.__new__

    def freeze(self: Any) -> Any:
        return new(record, get(self))

    return type(f"{record.__name__}Builder", (), {"__slots__": fields, "reset": ns["reset"], "freeze": freeze,
                                                   "__doc__": f"Builds a {record.__name__} by name."})
