"""The registry of controllers: a name → its master side, its slave side, what the metrics may ask.

``controller.name`` of a scenario is a key of :data:`REGISTRY`; the cores build
their side from it (:func:`master`, :func:`slave`) and never compare a name.
Adding a controller is one module with its two classes (the interface is
:mod:`tdpc_net.control`) and one line here (docs/design.md §3.12).
"""

from __future__ import annotations

from functools import partial
from typing import TYPE_CHECKING

from . import port_energy, table1
from .control import ControllerSpec, MasterControl, SlaveControl
from .anchored import AnchoredMaster, anchored_slave
from .ptdpc import CommandSlave, PredictiveMaster
from .tdpn import TdpnMaster, TdpnSlave
from .wave import WaveMaster, WaveSlave

if TYPE_CHECKING:
    from .scenario import Scenario

#: ``ptdpc-anchored``'s loop guard (docs/design.md §3.13)
LOOP_GAIN_MAX = 0.25
#: ``ptdpc-anchored``'s low-pass on α_s [Hz] (docs/design.md §3.13; the paper's controllers: 10 Hz)
ALPHA_S_CUTOFF_HZ = 3.0

REGISTRY: dict[str, ControllerSpec] = {spec.name: spec for spec in (
    ControllerSpec("none", partial(PredictiveMaster, rows=table1.OBSERVE_ONLY), CommandSlave, predicts=True,
                   summary="the predictive observer only, no correction"),
    ControllerSpec("tdpa", partial(PredictiveMaster, rows=table1.RYU), CommandSlave, predicts=True,
                   summary="Table I rows 1–5 with Ryu's rows 4/5 (the paper's baseline [5])"),
    ControllerSpec("ptdpc", partial(PredictiveMaster, rows=table1.PRINTED), CommandSlave, predicts=True,
                   summary="Table I rows 1–5 as printed (Fig. 5)"),
    ControllerSpec("ptdpc-deriv", partial(PredictiveMaster, rows=table1.WITH_DERIVATIVE), CommandSlave,
                   predicts=True, summary="Table I rows 1–6, the energy-derivative case (Fig. 6)"),
    ControllerSpec("ptdpc-anchored", AnchoredMaster, anchored_slave, predicts=True, slave_observer=True,
                   summary="Table I rows 1–6 on an observer re-anchored to the measured energy, "
                           "beside a TDPN split", derived_caps=True, loop_gain_max=LOOP_GAIN_MAX,
                   port_energy=port_energy.EXACT, alpha_s_cutoff_hz=ALPHA_S_CUTOFF_HZ),
    ControllerSpec("tdpn", TdpnMaster, TdpnSlave, slave_observer=True, port_energy=port_energy.EXACT,
                   summary="the Time Delay Power Network: an observer and a controller on each side"),
    ControllerSpec("wave", WaveMaster, WaveSlave, summary="wave variables with filtered received waves"),
)}

#: the controllers' names, in the registry's order
NAMES = tuple(REGISTRY)
#: the scenario's default controller (docs/design.md §3.13)
DEFAULT = "ptdpc-anchored"


def spec(name: str) -> ControllerSpec:
    """The registry entry of ``name`` (a validated scenario's ``controller.name``)."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(NAMES)}") from None


def master(scenario: Scenario) -> MasterControl:
    """The master side of the scenario's controller."""
    return spec(scenario.controller.name).master(scenario)


def slave(scenario: Scenario) -> SlaveControl:
    """The slave side of the scenario's controller."""
    return spec(scenario.controller.name).slave(scenario)
