"""What the scenario and the metrics know of each controller, without importing one: its name and its defaults.

A controller's entry names it, says in a line what it is, and gives the
defaults a scenario takes when it leaves a key unset and the facts the metrics
ask (does it predict, does its slave observe).  The classes that run it are
in :mod:`tdpc_net.controllers.registry`, which holds one entry for each name
here (docs/design.md §3.12).

Controllers from other packages are entries too: a package names a
:class:`PluggedController` — its :class:`ControllerInfo` and how to build its two
sides — under the entry-point group :data:`GROUP`::

    [project.entry-points."tdpc_net.controllers"]
    my-tdpc = "my_package.controller:CONTROLLER"

The entry point's name is the controller's ``controller.name``.  The group is read
once per process, the first time a name is looked up that is not built in (never
at import: a plugged module imports this package).  An entry point that does not
load, is not a :class:`PluggedController`, is named otherwise than its ``info`` or
takes a taken name is a :class:`PluginError` that names it and its distribution.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Callable

from ..port_energy import EXACT, SAMPLED

#: ``ptdpc-anchored``'s loop guard (docs/design.md §3.13)
LOOP_GAIN_MAX = 0.25
#: ``ptdpc-anchored``'s low-pass on α_s [Hz] (docs/design.md §3.13; the paper's controllers: 10 Hz)
ALPHA_S_CUTOFF_HZ = 3.0


@dataclass(frozen=True)
class ControllerInfo:
    """One controller's name, its one-line summary, its scenario defaults and what the metrics may ask."""

    name: str
    summary: str
    #: it predicts the slave force (the prediction error is a metric)
    predicts: bool = False
    #: the slave has an observer of its own (its W⁺ counts in ``min_W_J``)
    slave_observer: bool = False
    #: ``controller.derived_caps`` when the scenario leaves it unset
    derived_caps: bool = False
    #: ``controller.loop_gain_max`` when the scenario leaves it unset (inf: no guard)
    loop_gain_max: float = math.inf
    #: ``controller.port_energy`` when the scenario leaves it unset (:mod:`tdpc_net.port_energy`)
    port_energy: str = SAMPLED
    #: ``table1.alpha_s_cutoff_hz`` when the scenario leaves it unset (the Table I controllers)
    alpha_s_cutoff_hz: float = 10.0


CATALOG: dict[str, ControllerInfo] = {info.name: info for info in (
    ControllerInfo("none", "the predictive observer only, no correction", predicts=True),
    ControllerInfo("tdpa", "Table I rows 1–5 with Ryu's rows 4/5 (the paper's baseline [5])", predicts=True),
    ControllerInfo("ptdpc", "Table I rows 1–5 as printed (Fig. 5)", predicts=True),
    ControllerInfo("ptdpc-deriv", "Table I rows 1–6, the energy-derivative case (Fig. 6)", predicts=True),
    ControllerInfo("ptdpc-anchored", "Table I rows 1–6 on an observer re-anchored to the measured energy, "
                   "beside a TDPN split", predicts=True, slave_observer=True, derived_caps=True,
                   loop_gain_max=LOOP_GAIN_MAX, port_energy=EXACT, alpha_s_cutoff_hz=ALPHA_S_CUTOFF_HZ),
    ControllerInfo("tdpn", "the Time Delay Power Network: an observer and a controller on each side",
                   slave_observer=True, port_energy=EXACT),
    ControllerInfo("wave", "wave variables with filtered received waves"),
)}

#: the controllers' names, in the catalog's order
NAMES = tuple(CATALOG)
#: the scenario's default controller (docs/design.md §3.13)
DEFAULT = "ptdpc-anchored"


#: the entry-point group a package registers its controllers under
GROUP = "tdpc_net.controllers"


class PluginError(ValueError):
    """A plugged controller that cannot be used; the text names the entry point and its package."""


@dataclass(frozen=True)
class PluggedController:
    """What a package registers: its controller's catalog entry and how to build its two sides from a
    scenario (a :class:`~tdpc_net.controllers.interface.MasterControl`, a ``SlaveControl``)."""

    info: ControllerInfo
    master: Callable[[Any], Any]
    slave: Callable[[Any], Any]
    #: the distribution it came from (set when it is loaded)
    distribution: str = ""


@functools.cache
def plugged() -> dict[str, PluggedController]:
    """Every controller of the entry-point group :data:`GROUP`, by name (loaded once per process)."""
    found: dict[str, PluggedController] = {}
    for ep in metadata.entry_points(group=GROUP):
        dist = ep.dist.name if ep.dist is not None else "?"
        where = f"entry point {ep.name!r} = {ep.value!r} of {dist}"
        try:
            obj = ep.load()
        except Exception as exc:
            raise PluginError(f"{where} does not load: {type(exc).__name__}: {exc}") from exc
        if not isinstance(obj, PluggedController):
            raise PluginError(f"{where} is a {type(obj).__name__}, not a tdpc_net PluggedController")
        if obj.info.name != ep.name:
            raise PluginError(f"{where}: its info names it {obj.info.name!r}")
        if ep.name in CATALOG or ep.name in found:
            raise PluginError(f"{where}: the name {ep.name!r} is taken")
        found[ep.name] = PluggedController(obj.info, obj.master, obj.slave, dist)
    return found


def info(name: str) -> ControllerInfo:
    """The catalog entry of ``name``, built in or plugged."""
    if name in CATALOG:
        return CATALOG[name]
    if name in plugged():
        return plugged()[name].info
    raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(names())}")


def names() -> tuple[str, ...]:
    """Every controller's name: the built-in ones, then the plugged ones."""
    return NAMES + tuple(plugged())


def known(name: str) -> bool:
    """Whether ``name`` is a controller, built in or plugged."""
    return name in CATALOG or name in plugged()
