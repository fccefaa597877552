"""One interface for every controller: the registry builds both sides, the cores never ask a name."""

import re
from pathlib import Path

import numpy as np
import pytest

from tdpc_net import metrics
from tdpc_net.controllers import catalog, registry
from tdpc_net.controllers.catalog import CATALOG, ControllerInfo
from tdpc_net.controllers.estimator import RandomWalkKalman
from tdpc_net.controllers.interface import MasterControl, SlaveControl
from tdpc_net.controllers.lowpass import FirstOrderLowPass
from tdpc_net.controllers.observer import PassivityObserver
from tdpc_net.controllers.predictor import ArxPredictor
from tdpc_net.controllers.registry import REGISTRY, ControllerSpec
from tdpc_net.history import SlotHistory
from tdpc_net.master import MasterCore
from tdpc_net.scenario import CONTROLLERS, Scenario
from tdpc_net.simulator import simulate
from tdpc_net.slave import SlaveCore

ROOT = Path(__file__).resolve().parent.parent


def test_the_registry_holds_the_catalogs_names():
    assert tuple(REGISTRY) == tuple(CATALOG) == CONTROLLERS == (
        "none", "tdpa", "ptdpc", "ptdpc-deriv", "ptdpc-anchored", "tdpn", "wave")
    for name in REGISTRY:
        sc = Scenario().with_overrides({"controller.name": name})
        assert isinstance(registry.master(sc), MasterControl) and isinstance(registry.slave(sc), SlaveControl)
        assert catalog.info(name).summary
    assert catalog.DEFAULT in CATALOG and Scenario().controller.name == catalog.DEFAULT


def test_an_unknown_name_is_named():
    with pytest.raises(ValueError, match="unknown controller 'damper'; choose one of none, tdpa"):
        catalog.info("damper")
    with pytest.raises(ValueError, match="unknown controller 'damper'; choose one of none, tdpa"):
        registry.spec("damper")


def test_the_cores_never_compare_a_controllers_name():
    pattern = re.compile(r'"(tdpn|wave|ptdpc|ptdpc-deriv|tdpa|none)"|PREDICTIVE|variant')
    for module in ("master.py", "slave.py", "metrics.py"):
        text = (ROOT / "tdpc_net" / module).read_text(encoding="utf-8")
        assert not pattern.search(text), (module, pattern.search(text).group(0))


#: the state a controller keeps: none of it may live in a core
CONTROLLER_STATE = (RandomWalkKalman, ArxPredictor, PassivityObserver, FirstOrderLowPass, SlotHistory)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_a_core_holds_no_state_of_a_controller(name):
    sc = Scenario().with_overrides({"controller.name": name})
    for core in (MasterCore(sc, control=registry.master(sc)), SlaveCore(sc, control=registry.slave(sc))):
        held = {k: type(v).__name__ for k, v in vars(core).items() if isinstance(v, CONTROLLER_STATE)}
        assert not held, held                         # a controller's state is its object's, not the core's
        other = Scenario()                            # the same attributes for every controller
        side = registry.master if isinstance(core, MasterCore) else registry.slave
        assert set(vars(core)) == set(vars(type(core)(other, control=side(other))))
    master = MasterCore(sc, control=registry.master(sc)).control
    assert hasattr(master, "kf") == catalog.info(name).predicts     # an estimator only where one runs
    assert hasattr(master, "filter") == (name == "wave")


class DamperMaster(MasterControl):
    """docs/design.md §3.12's example: a constant damping at the master."""

    def __init__(self, scenario):
        self.alpha_m = 0.5

    def step(self, n, v_m, newest_n, port, tick):
        tick.P_m_W = tick.f_md_N * v_m
        tick.alpha_m, tick.f_pc_N = self.alpha_m, self.alpha_m * v_m


def test_adding_a_controller_is_one_class_a_catalog_entry_and_one_registry_line(monkeypatch):
    monkeypatch.setitem(CATALOG, "damper", ControllerInfo("damper", "constant damping at the master"))
    monkeypatch.setitem(REGISTRY, "damper", ControllerSpec(DamperMaster, lambda scenario: SlaveControl()))
    sc = Scenario().with_overrides({"controller.name": "damper", "timing.duration_s": 4.0})
    r = simulate(sc)
    M = r.master
    assert np.array_equal(M["f_pc_N"], 0.5 * M["v_m_mps"])
    assert np.array_equal(M["f_m_N"], M["f_md_N"] + M["f_pc_N"])
    assert np.all(M["v_pc_mps"] == 0.0) and np.all(M["case"] == 0)
    m = metrics.compute(r)
    assert m["controller"] == "damper" and np.isnan(m["rms_f_pred_N"]) and m["peak_f_pc_N"] > 0
