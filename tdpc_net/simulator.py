"""Offline simulator: both cores in lockstep through two delay lines, on a virtual clock.

Master and slave run on one tick grid ``t_m = m·ΔT`` (integer nanoseconds).  One
tick is, in this order::

    slave.measure(m)      → backward packet for slot m − D, sent at t_m
    deliver backward      → master inbox: every packet due ≤ t_m
    master.step(m, inbox) → forward packet m, sent at t_m
    deliver forward       → slave inbox: every packet due ≤ t_m
    slave.actuate(m, ...) → apply slot m − D, advance

so a zero delay is a true zero (the master sees f_s(n) at tick n) and a delay
of d ticks is exactly d ticks.  The delay lines take any delay model
(:mod:`tdpc_net.delay`), so netem-style profiles plug in unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .controllers import registry
from . import profiles as _profiles
from .columns import records_to_columns
from .delay import ConstantDelay, DelayLine, DelayModel
from .gc_pause import paused_gc
from .master import MASTER_FIELDS, MasterCore
from .profiles import Profile
from .scenario import Scenario, ScenarioError, check_history
from .slave import SLAVE_FIELDS, SlaveCore

@dataclass
class SimResult:
    """Per-tick columns of both sides, final energies and message counts."""

    scenario: Scenario
    master: dict[str, np.ndarray]
    slave: dict[str, np.ndarray]
    final_E_m_cont_J: float
    final_E_s_cont_J: float
    counts: dict[str, int] = field(default_factory=dict)
    playout_ticks: int = 0
    profile: str | None = None
    #: duration of every master step [ns], when ``simulate`` was given a clock
    master_step_ns: np.ndarray | None = None


def with_profile_delays(scenario: Scenario, profile: Profile) -> Scenario:
    """The scenario with the profile's initial base delays as its Tf, Tb (what the summary reports)."""
    return scenario.with_overrides({"delay.tf_s": profile.forward.base_delay_ms(0.0) / 1e3,
                                    "delay.tb_s": profile.backward.base_delay_ms(0.0) / 1e3})


def simulate(scenario: Scenario, *, profile: Profile | None = None,
             forward: DelayModel | None = None, backward: DelayModel | None = None,
             playout_ticks: int | None = None,
             clock_ns: Callable[[], int] | None = None) -> SimResult:
    """Run the scenario for ``scenario.n_ticks`` ticks.

    Parameters
    ----------
    scenario : validated scenario.
    profile : a netem-style delay profile; it gives both delay models and the
        playout delay (:func:`tdpc_net.profiles.playout_ticks`), exactly as the
        real-time relay and slave use them.
    forward, backward : delay models; default the profile's, else the scenario's
        constant Tf and Tb.
    playout_ticks : the slave's D; default from the profile, else the scenario.
    clock_ns : optional clock (e.g. ``time.perf_counter_ns``) given by a benchmark
        to time each master step; the simulation itself never reads a clock.
    """
    with paused_gc():       # the records are freed by reference counting, never scanned (gc_pause)
        sim = Simulation(scenario, profile=profile, forward=forward, backward=backward,
                         playout_ticks=playout_ticks, clock_ns=clock_ns)
        sim.advance(scenario.n_ticks)
        result = sim.result()
        del sim
    return result


class Simulation:
    """The simulator's run, advanced a stretch at a time: :func:`simulate` in steps.

    ``advance(m)`` runs up to tick ``m``; ``result()`` is the run so far, as
    :func:`simulate` of a scenario that long would return it, to the bit (a core
    never looks at the run's length).  A stability map uses it to stop a cell
    that is already unstable, and to judge a boundary cell on a longer run
    without running its first part again (docs/maps.md).  The parameters are
    :func:`simulate`'s.
    """

    def __init__(self, scenario: Scenario, *, profile: Profile | None = None,
                 forward: DelayModel | None = None, backward: DelayModel | None = None,
                 playout_ticks: int | None = None,
                 clock_ns: Callable[[], int] | None = None):
        if scenario.master.device != "model":
            raise ScenarioError(f"master.device = {scenario.master.device!r}: the device is a process of its own "
                                "and the offline simulator has none; run it with `tdpc-net demo` (docs/devices.md)")
        if scenario.slave.robot != "model":
            raise ScenarioError(f"slave.robot = {scenario.slave.robot!r}: the robot is a process of its own and the "
                                "offline simulator has none; run it with `tdpc-net demo`, or step a MuJoCo model "
                                "offline with slave.plant = mujoco (docs/devices.md)")
        if scenario.operator.excitation == "live":
            raise ScenarioError("operator.excitation = live: the command arrives while a run goes, and the "
                                "offline simulator has no one to send it; run it with `tdpc-net demo --operator web` "
                                "(docs/devices.md)")
        if profile is not None:
            forward = forward or profile.sampler("forward")
            backward = backward or profile.sampler("backward")
            if playout_ticks is None:
                playout_ticks = _profiles.playout_ticks(profile, scenario.dt_ns)
            check_history(scenario, _profiles.max_round_trip_ticks(profile, scenario.dt_ns))
        self.scenario, self.profile, self.clock_ns = scenario, profile, clock_ns
        self.master = MasterCore(scenario, control=registry.master(scenario))
        self.slave = SlaveCore(scenario, playout_ticks, control=registry.slave(scenario))
        self.fwd = DelayLine(forward or ConstantDelay(scenario.delay.tf_s))
        self.bwd = DelayLine(backward or ConstantDelay(scenario.delay.tb_s))
        #: the next tick to run
        self.tick = 0
        self.master_rows: list[tuple] = []
        self.slave_rows: list[tuple] = []
        self._step_ns: list[int] = []

    def advance(self, until: int) -> None:
        """Run ticks ``self.tick … until − 1``."""
        dt_ns, clock_ns = self.scenario.dt_ns, self.clock_ns
        fwd, bwd, step_ns = self.fwd, self.bwd, self._step_ns
        m_append, s_append = self.master_rows.append, self.slave_rows.append
        measure, actuate, step = self.slave.measure, self.slave.actuate, self.master.step
        with paused_gc():
            for m in range(self.tick, until):
                now = m * dt_ns
                back = measure(m)
                if back is not None:
                    bwd.send(back, now)
                inbox = bwd.deliver(now)
                if clock_ns is None:
                    pkt, rec = step(m, inbox)
                else:
                    t0 = clock_ns()
                    pkt, rec = step(m, inbox)
                    step_ns.append(clock_ns() - t0)
                m_append(rec)
                fwd.send(pkt, now)
                s_append(actuate(m, fwd.deliver(now)))
        self.tick = max(self.tick, until)

    def result(self) -> SimResult:
        """The run so far, as columns (its scenario's duration the ticks run)."""
        sc = self.scenario
        if self.tick != sc.n_ticks:
            sc = sc.with_overrides({"timing.duration_s": self.tick * sc.timing.dt_s})
        if sc.n_ticks != self.tick:
            raise ValueError(f"{self.tick} ticks of {sc.timing.dt_s} s are no whole duration the scenario can hold")
        master, slave = self.master, self.slave
        return SimResult(sc, records_to_columns(self.master_rows, MASTER_FIELDS),
                         records_to_columns(self.slave_rows, SLAVE_FIELDS),
                         master.plant.E_m_cont_J, slave.plant.E_s_cont_J,
                         _counts(master, slave, self.fwd, self.bwd), slave.playout_ticks,
                         self.profile.name if self.profile else None,
                         np.array(self._step_ns, dtype=np.int64) if self.clock_ns is not None else None)


def _counts(master: MasterCore, slave: SlaveCore, fwd: DelayLine, bwd: DelayLine) -> dict[str, int]:
    """Every message of both directions and what each core did with it."""
    counts = {}
    for name, line in (("fwd", fwd), ("bwd", bwd)):
        counts.update({f"{name}_sent": line.n_sent, f"{name}_delivered": line.n_delivered,
                       f"{name}_dropped": line.n_dropped, f"{name}_duplicated": line.n_duplicated,
                       f"{name}_invalid": line.n_invalid, f"{name}_in_flight": len(line)})
    counts.update(slave_late=slave.n_late, slave_duplicate=slave.n_duplicate,
                  slave_missed=slave.n_missed, master_stale=master.n_stale,
                  master_truncated=master.n_truncated, master_too_old=master.n_too_old,
                  master_rebooked=master.n_rebooked)
    return counts

