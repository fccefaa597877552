"""The registry of controllers: a name → the classes of its master side and its slave side.

``controller.name`` of a scenario is a key of :data:`REGISTRY` (and of
:data:`tdpc_net.controllers.catalog.CATALOG`, which says what the scenario and
the metrics know of it); whoever builds a core builds its side from here
(:func:`master`, :func:`slave`) and hands it in: no core compares a name or
imports a controller.  Adding a controller is one module with its two classes
(the interface is :mod:`tdpc_net.controllers.interface`), one entry in the
catalog and one line here (docs/design.md §3.12); a controller of another package
plugs in through an entry point instead (:func:`tdpc_net.controllers.catalog.plugged`).
"""

from __future__ import annotations

from functools import partial
from typing import TYPE_CHECKING, Callable, NamedTuple

from . import catalog, table1
from .catalog import NAMES
from .interface import MasterControl, SlaveControl
from .ptdpc import CommandSlave, PredictiveMaster
from .ptdpc_anchored import AnchoredMaster, anchored_slave
from .tdpn import TdpnMaster, TdpnSlave
from .wave import WaveMaster, WaveSlave

if TYPE_CHECKING:
    from ..scenario import Scenario


class ControllerSpec(NamedTuple):
    """One registry entry: how to build a controller's two sides from a scenario."""

    master: Callable[[Scenario], MasterControl]
    slave: Callable[[Scenario], SlaveControl]


REGISTRY: dict[str, ControllerSpec] = {
    "none": ControllerSpec(partial(PredictiveMaster, rows=table1.OBSERVE_ONLY), CommandSlave),
    "tdpa": ControllerSpec(partial(PredictiveMaster, rows=table1.RYU), CommandSlave),
    "ptdpc": ControllerSpec(partial(PredictiveMaster, rows=table1.PRINTED), CommandSlave),
    "ptdpc-deriv": ControllerSpec(partial(PredictiveMaster, rows=table1.WITH_DERIVATIVE), CommandSlave),
    "ptdpc-anchored": ControllerSpec(AnchoredMaster, anchored_slave),
    "tdpn": ControllerSpec(TdpnMaster, TdpnSlave),
    "wave": ControllerSpec(WaveMaster, WaveSlave),
}
if tuple(REGISTRY) != NAMES:           # one entry for each name of the catalog, in its order
    raise ImportError(f"the registry {tuple(REGISTRY)} and the catalog {NAMES} disagree")


def spec(name: str) -> ControllerSpec:
    """The registry entry of ``name`` (a validated scenario's ``controller.name``), built in or plugged."""
    catalog.info(name)                    # an unknown name is named there
    if name in REGISTRY:
        return REGISTRY[name]
    plug = catalog.plugged()[name]
    return ControllerSpec(plug.master, plug.slave)


def master(scenario: Scenario) -> MasterControl:
    """The master side of the scenario's controller."""
    return spec(scenario.controller.name).master(scenario)


def slave(scenario: Scenario) -> SlaveControl:
    """The slave side of the scenario's controller."""
    return spec(scenario.controller.name).slave(scenario)
