"""The scenario: every physical and controller parameter of a run, validated once.

A :class:`Scenario` is a tree of frozen dataclasses, one per section of a TOML
file (``[operator]``, ``[master]``, ``[slave]``, ``[environment]``,
``[sensor]``, ``[estimator]``, ``[predictor]``, ``[controller]``, ``[table1]``, ``[wave]``,
``[timing]``, ``[delay]``, ``[metrics]``).  The defaults are the paper scenario of docs/design.md §1.5 and the
reference controller settings of docs/design.md §1.3–1.4; ``tdpc_net/scenarios/paper.toml``
spells them out.

Every field carries its unit and its admissible range in ``metadata``; the
range is checked in ``__post_init__`` so that a scenario that exists is a
valid one.  Errors name the dotted key (``slave.mass_kg``) and the file.
"""

from __future__ import annotations

import dataclasses
import math
from decimal import Decimal
import tomllib
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from .controllers import catalog
from .controllers.catalog import NAMES as CONTROLLERS
from .environment import MODELS as ENVIRONMENT_REGISTRY
from .environment import StiffnessSchedule
from .environment import from_config as environment_model
from .excitation import NAMES as EXCITATIONS
from .excitation import Excitation, ExcitationError
from .excitation import from_operator as excitation_from_operator
from .limits import Limits
from .limits import derived as derived_limits
from .port_energy import MODES as PORT_ENERGY_MODES
from .port_energy import counts_exactly
from .tomlfile import read_toml

#: ``environment.model`` (:mod:`tdpc_net.environment`)
ENVIRONMENT_MODELS = tuple(ENVIRONMENT_REGISTRY)

#: ``master.device``: the scenario's own operator and device model, or a device process (docs/devices.md)
DEVICES = ("model", "external")

#: the records of a run live in memory (~300 B per tick): a bound that fails early
MAX_TICKS = 20_000_000


class ScenarioError(ValueError):
    """A scenario file, key or value is not acceptable."""


def _num(default: float | None, unit: str, *, min: float | None = None,
         max: float | None = None, strict_min: bool = False,
         allow_inf: bool = False, doc: str = "") -> Any:
    return field(default=default, metadata=dict(
        unit=unit, min=min, max=max, strict_min=strict_min,
        allow_inf=allow_inf, doc=doc))


def _check_number(key: str, value: Any, meta: Mapping[str, Any], want_int: bool) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{key}: expected a number, got {value!r}")
    if want_int and not isinstance(value, int):
        raise ScenarioError(f"{key}: expected an integer, got {value!r}")
    if math.isnan(value):
        raise ScenarioError(f"{key}: NaN is not allowed")
    if math.isinf(value) and not (meta.get("allow_inf") and value > 0):
        raise ScenarioError(f"{key}: {value} is not allowed (must be finite)")
    lo, hi = meta.get("min"), meta.get("max")
    if lo is not None:
        if meta.get("strict_min") and not value > lo:
            raise ScenarioError(f"{key}: must be > {lo:g}, got {value!r}")
        if not value >= lo:
            raise ScenarioError(f"{key}: must be >= {lo:g}, got {value!r}")
    if hi is not None and not value <= hi:
        raise ScenarioError(f"{key}: must be <= {hi:g}, got {value!r}")


class _Section:
    """Mixin: validate every field of a section against its metadata."""

    _section: str = ""

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            key = f"{self._section}.{f.name}"
            if f.type in ("float", "int"):
                _check_number(key, value, f.metadata, f.type == "int")
                if f.type == "float" and isinstance(value, int):
                    object.__setattr__(self, f.name, float(value))
            elif f.type == "int | None":
                if value is not None:
                    _check_number(key, value, f.metadata, True)
            elif f.type == "float | None":
                if value is not None:
                    _check_number(key, value, f.metadata, False)
                    object.__setattr__(self, f.name, float(value))
            elif f.type == "bool | None":
                if value is not None and not isinstance(value, bool):
                    raise ScenarioError(f"{key}: expected true or false, got {value!r}")
            elif f.type == "bool":
                if not isinstance(value, bool):
                    raise ScenarioError(f"{key}: expected true or false, got {value!r}")
            elif f.type in ("str", "str | None"):
                if not isinstance(value, str) and not (value is None and f.type == "str | None"):
                    raise ScenarioError(f"{key}: expected a string, got {value!r}")
            elif f.type == "tuple[float, ...]":
                if not isinstance(value, (list, tuple)):
                    raise ScenarioError(f"{key}: expected a list of numbers, got {value!r}")
                for i, v in enumerate(value):
                    _check_number(f"{key}[{i}]", v, f.metadata, False)
                object.__setattr__(self, f.name, tuple(float(v) for v in value))
            elif f.type == "tuple[tuple[float, float], ...]":
                if not isinstance(value, (list, tuple)):
                    raise ScenarioError(f"{key}: expected a list of [t_s, value] pairs, got {value!r}")
                pairs = []
                for i, pair in enumerate(value):
                    if not isinstance(pair, (list, tuple)) or len(pair) != 2:
                        raise ScenarioError(f"{key}[{i}]: expected a pair [t_s, value], got {pair!r}")
                    for j, v in enumerate(pair):
                        _check_number(f"{key}[{i}][{j}]", v, f.metadata, False)
                    pairs.append((float(pair[0]), float(pair[1])))
                object.__setattr__(self, f.name, tuple(pairs))
            else:  # pragma: no cover - a programming error, not input
                raise TypeError(f"unsupported field type {f.type} for {key}")
        self._validate()

    def _validate(self) -> None:
        """Cross-field checks of a section; override where needed."""


@dataclass(frozen=True)
class OperatorConfig(_Section):
    """Operator hand: a PD tracking a velocity command ``v_cmd`` (docs/design.md §1.5, §3.15).

    The command is ``excitation`` (:mod:`tdpc_net.excitation`): the paper's
    ``v_cmd = a·sin(2πft)``, a multisine, a linear chirp, or a recorded trajectory.
    """

    _section = "operator"
    excitation: str = field(default="sine", metadata=dict(
        unit="-", doc="the command: " + " | ".join(EXCITATIONS)))
    amplitude_mps: float = _num(0.24, "m/s", min=0.0, doc="command velocity amplitude a (sine, chirp; live: its bound)")
    frequency_hz: float = _num(2.0, "Hz", min=0.0, strict_min=True, max=1000.0,
                               doc="command frequency f (sine; live: its highest)")
    frequencies_hz: tuple[float, ...] = field(default=(), metadata=dict(
        unit="Hz", min=0.0, strict_min=True, max=1000.0, doc="the multisine's frequencies"))
    amplitudes_mps: tuple[float, ...] = field(default=(), metadata=dict(
        unit="m/s", min=0.0, doc="the multisine's velocity amplitudes, one per frequency"))
    f0_hz: float = _num(0.2, "Hz", min=0.0, strict_min=True, max=1000.0, doc="the chirp's start frequency")
    f1_hz: float = _num(10.0, "Hz", min=0.0, strict_min=True, max=1000.0, doc="the chirp's end frequency")
    sweep_s: float = _num(20.0, "s", min=0.0, strict_min=True, doc="the chirp's sweep time (then it stays at f1)")
    trajectory_csv: str | None = field(default=None, metadata=dict(
        unit="-", doc="trajectory: a CSV of t_s and x_m or v_mps (relative to the scenario file)"))
    B_h: float = _num(0.6, "N·s/m", min=0.0, doc="hand damping")
    K_h: float = _num(10.0, "N/m", min=0.0, doc="hand stiffness")

    def _validate(self) -> None:
        if self.excitation not in EXCITATIONS:
            raise ScenarioError(f"operator.excitation: unknown {self.excitation!r}; "
                                f"choose one of {', '.join(EXCITATIONS)}")
        if self.excitation == "multisine" and (not self.frequencies_hz
                                               or len(self.frequencies_hz) != len(self.amplitudes_mps)):
            raise ScenarioError(
                f"operator.frequencies_hz, operator.amplitudes_mps: a multisine needs one amplitude per "
                f"frequency, at least one; got {len(self.frequencies_hz)} and {len(self.amplitudes_mps)}")
        if self.excitation == "trajectory" and not self.trajectory_csv:
            raise ScenarioError("operator.trajectory_csv: the trajectory excitation needs a CSV file")


@dataclass(frozen=True)
class MasterConfig(_Section):
    """Master haptic device: a point mass driven by hand and displayed force."""

    _section = "master"
    mass_kg: float = _num(0.2, "kg", min=0.0, strict_min=True, doc="device mass m_m")
    device: str = field(default="model", metadata=dict(
        unit="-", doc="model (the operator and device of this scenario, inside the master) | external "
                      "(a device process over the device contract, docs/devices.md)"))
    device_timeout_s: float = _num(0.05, "s", min=0.0, strict_min=True,
                                   doc="external device: no state for this long → the master's safe state")

    def _validate(self) -> None:
        if self.device not in DEVICES:
            raise ScenarioError(f"master.device: unknown {self.device!r}; choose one of {', '.join(DEVICES)}")


@dataclass(frozen=True)
class SlaveConfig(_Section):
    """Slave arm: a point mass with a PI velocity loop on the held command v_sd."""

    _section = "slave"
    mass_kg: float = _num(0.5, "kg", min=0.0, strict_min=True, doc="arm mass m_s")
    Kp: float = _num(30.0, "N·s/m", min=0.0, doc="velocity loop proportional gain")
    Ki: float = _num(300.0, "N/m", min=0.0, doc="velocity loop integral gain")
    plant: str = field(default="model", metadata=dict(
        unit="-", doc="model (the exact maps of the built-in arm and environment) | mujoco (a MuJoCo model, "
                      "slave.mujoco_model; the optional extra tdpc-net[mujoco])"))
    mujoco_model: str | None = field(default=None, metadata=dict(
        unit="-", doc="slave.plant = mujoco: a shipped model (mujoco-spring, mujoco-contact, mujoco-wrist) or "
                      "an XML file"))

    robot: str = field(default="model", metadata=dict(
        unit="-", doc="model (the slave process steps slave.plant itself) | external (a robot process over "
                      "the robot contract, docs/devices.md)"))
    robot_timeout_s: float = _num(0.05, "s", min=0.0, strict_min=True,
                                  doc="external robot: no state for this long → the slave's safe state")

    def _validate(self) -> None:
        if self.robot not in ("model", "external"):
            raise ScenarioError(f"slave.robot: unknown {self.robot!r}; choose one of model, external")
        if self.plant not in ("model", "mujoco"):
            raise ScenarioError(f"slave.plant: unknown {self.plant!r}; choose one of model, mujoco")
        if self.plant == "mujoco" and self.mujoco_model is None:
            raise ScenarioError("slave.mujoco_model: slave.plant = mujoco needs a model (mujoco-spring, "
                                "mujoco-contact, mujoco-wrist or an XML file)")


@dataclass(frozen=True)
class EnvironmentConfig(_Section):
    """What the slave touches (:mod:`tdpc_net.environment`): the paper's spring–damper by default."""

    _section = "environment"
    model: str = field(default="spring-damper", metadata=dict(
        unit="-", doc="spring-damper (always in contact) | wall (Kelvin–Voigt, free space before "
                      "wall_x_m) | hunt-crossley"))
    K: float = _num(5.0, "N/m", min=0.0, doc="environment stiffness (hunt-crossley: N/mⁿ)")
    B: float = _num(0.5, "N·s/m", min=0.0, doc="environment damping (spring-damper, wall)")
    wall_x_m: float = _num(0.0, "m", doc="where contact begins (wall, hunt-crossley); the slave starts at 0")
    exponent: float = _num(1.5, "-", min=0.0, strict_min=True, doc="Hunt–Crossley exponent n")
    damping_s_per_m: float = _num(0.2, "s/m", min=0.0, doc="Hunt–Crossley damping α: f = K δⁿ (1 + α v)")
    K_steps: tuple[tuple[float, float], ...] = field(default=(), metadata=dict(
        unit="[s, N/m]", min=0.0, doc="[[t_s, K], …]: the stiffness from the first tick at or after t_s"))

    def _validate(self) -> None:
        if self.model not in ENVIRONMENT_MODELS:
            raise ScenarioError(f"environment.model: unknown {self.model!r}; "
                                f"choose one of {', '.join(ENVIRONMENT_MODELS)}")
        times = [t for t, _ in self.K_steps]
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ScenarioError(f"environment.K_steps: the times must increase, got {times}")


@dataclass(frozen=True)
class SensorConfig(_Section):
    """The slave's sensors (:mod:`tdpc_net.sensor`); all zero: perfect, the paper's."""

    _section = "sensor"
    force_noise_std_N: float = _num(0.0, "N", min=0.0, doc="standard deviation of white force noise")
    force_quantum_N: float = _num(0.0, "N", min=0.0, doc="force sensor resolution (0: none)")
    position_quantum_m: float = _num(0.0, "m", min=0.0,
                                     doc="encoder resolution (0: none); v_s then by differencing")
    seed: int = _num(0, "-", min=0, doc="seed of the noise generator")


@dataclass(frozen=True)
class EstimatorConfig(_Section):
    """Random-walk Kalman filter of the ARX(3,3) parameters, eqs. (16)–(17)."""

    _section = "estimator"
    P0: float = _num(100.0, "-", min=0.0, strict_min=True, doc="initial covariance P0 = P0·I")
    R1_per_s: float = _num(1e-5, "1/s", min=0.0,
                           doc="random-walk covariance per second: R1 = R1_per_s·ΔT·I each tick (docs/design.md §1.3)")
    R2: float = _num(1e-6, "N²", min=0.0, strict_min=True, doc="measurement noise variance")
    theta0: tuple[float, ...] = field(
        default=(0.0,) * 6,
        metadata=dict(unit="-", doc="initial θ = [β1 β2 β3 γ1 γ2 γ3]"))

    def _validate(self) -> None:
        if len(self.theta0) != 6:
            raise ScenarioError(
                f"estimator.theta0: expected 6 numbers [β1 β2 β3 γ1 γ2 γ3], got {len(self.theta0)}")


@dataclass(frozen=True)
class PredictorConfig(_Section):
    """k-step ARX predictor with saturation (Section III-A)."""

    _section = "predictor"
    f_max_N: float = _num(2.0, "N", min=0.0, strict_min=True, doc="saturation of the predicted force")
    history_ticks: int = _num(4096, "ticks", min=16, max=1 << 22,
                              doc="slot history kept by the master; bounds the prediction horizon")


@dataclass(frozen=True)
class ControllerConfig(_Section):
    """The controller by name, and the guards and caps its corrections share (docs/design.md §1.4)."""

    _section = "controller"
    name: str = field(default=catalog.DEFAULT, metadata=dict(
        unit="-", doc="one of " + ", ".join(CONTROLLERS) + ", or a plugged one (`tdpc-net controllers`)"))
    eps_v2: float = _num(1e-8, "m²/s²", min=0.0,
                         doc="guard: no master action when v_m² < eps_v2")
    eps_f2: float = _num(1e-6, "N²", min=0.0,
                         doc="guard: no slave action when f̂_s² < eps_f2")
    f_pc_max_N: float = _num(2.0, "N", min=0.0, strict_min=True, allow_inf=True,
                             doc="cap on |f_PC|")
    v_pc_max_mps: float = _num(0.5, "m/s", min=0.0, strict_min=True, allow_inf=True,
                               doc="cap on |v_PC|")
    derived_caps: bool | None = field(default=None, metadata=dict(
        unit="-", doc="caps and predictor.f_max_N derived from [environment] and [operator] instead of "
                      "the stated ones; unset: the controller's default (docs/design.md §3.13)"))
    loop_gain_max: float | None = _num(
        None, "-", min=0.0, strict_min=True, allow_inf=True,
        doc="guard: α_s·|γ1| and α_m·ΔT/m_m ≤ this (inf: none); unset: the controller's default "
            "(docs/design.md §3.13)")
    port_energy: str | None = field(default=None, metadata=dict(
        unit="-", doc="the TDPN ledgers count " + " | ".join(PORT_ENERGY_MODES) + " energy; unset: the "
                      "controller's default (docs/design.md §3.14)"))
    plant_rate_guard: bool = field(default=False, metadata=dict(
        unit="-", doc="the slave port's TDPN guard also at the plant's own steps (slave.plant = mujoco, or a "
                      "robot process that runs it): no step's output beyond the master's input energy received "
                      "(docs/design.md §3.16)"))

    def _validate(self) -> None:
        if not catalog.known(self.name):
            raise ScenarioError(f"controller.name: unknown controller {self.name!r}; "
                                f"choose one of {', '.join(catalog.names())}")
        if self.port_energy is not None and self.port_energy not in PORT_ENERGY_MODES:
            raise ScenarioError(f"controller.port_energy: unknown {self.port_energy!r}; "
                                f"choose one of {', '.join(PORT_ENERGY_MODES)}")


@dataclass(frozen=True)
class Table1Config(_Section):
    """The Table I controllers' own settings (``none``, ``tdpa``, ``ptdpc``, ``ptdpc-deriv``, ``ptdpc-anchored``)."""

    _section = "table1"
    alpha_s_cutoff_hz: float | None = _num(None, "Hz", min=0.0, strict_min=True, allow_inf=True,
                                           doc="first-order low-pass on α_s; inf = unfiltered; unset: the "
                                               "controller's default (docs/design.md §3.13)")


@dataclass(frozen=True)
class WaveConfig(_Section):
    """The wave-variable controller's own settings (``wave``)."""

    _section = "wave"
    b_Nspm: float = _num(1.0, "N·s/m", min=0.0, strict_min=True, doc="wave impedance b")
    filter_hz: float = _num(5.0, "Hz", min=0.0, strict_min=True, allow_inf=True,
                            doc="first-order low-pass on each received wave; inf = none")


@dataclass(frozen=True)
class TimingConfig(_Section):
    """Sample time and run length."""

    _section = "timing"
    dt_s: float = _num(0.01, "s", min=1e-5, max=1.0, doc="sample time ΔT")
    duration_s: float = _num(20.0, "s", min=0.0, strict_min=True, doc="run length")
    realtime_scheduling: bool = field(default=False, metadata=dict(
        unit="-", doc="real-time runs: the paced threads under SCHED_FIFO with memory locked, where the "
                      "OS permits it (--rt, docs/runtime.md)"))


@dataclass(frozen=True)
class DelayConfig(_Section):
    """Constant one-way delays and the slave's playout buffer (docs/design.md §1.2)."""

    _section = "delay"
    tf_s: float = _num(0.2, "s", min=0.0, max=60.0, doc="forward delay master→slave")
    tb_s: float = _num(0.3, "s", min=0.0, max=60.0, doc="backward delay slave→master")
    playout_ticks: int | None = field(default=None, metadata=dict(
        unit="ticks", min=0, doc="slave applies packet n at its tick n + D; default ceil(Tf/ΔT)"))


@dataclass(frozen=True)
class MetricsConfig(_Section):
    """Thresholds of the ``stable`` verdict (docs/metrics.md)."""

    _section = "metrics"
    stable_v_factor: float = _num(
        10.0, "-", min=0.0, strict_min=True,
        doc="stable only if max |v_m|, |v_s| ≤ factor · command amplitude (+ stable_v_floor_mps)")
    stable_v_floor_mps: float = _num(0.05, "m/s", min=0.0, doc="absolute slack of the velocity bound")
    stable_growth_max: float = _num(
        1.5, "-", min=1.0,
        doc="stable only if the level (p99) of |v| over the last quarter ≤ this · that of the second quarter")
    passive_floor_J: float = _num(
        1e-3, "J", min=0.0, doc="passive only if min W_true ≥ −max(passive_floor_J, passive_fraction·E_in_m)")
    passive_fraction: float = _num(
        0.01, "-", min=0.0, max=1.0,
        doc="of E_in_m, the energy the operator put into the master port (see passive_floor_J)")
    settle_s: float = _num(5.0, "s", min=0.0,
                           doc="start-up excluded from the *_settled metrics")


@dataclass(frozen=True)
class Scenario:
    """A whole run: plants, controller, timing and constant delays."""

    operator: OperatorConfig = field(default_factory=OperatorConfig)
    master: MasterConfig = field(default_factory=MasterConfig)
    slave: SlaveConfig = field(default_factory=SlaveConfig)
    environment: EnvironmentConfig = field(default_factory=EnvironmentConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    predictor: PredictorConfig = field(default_factory=PredictorConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    table1: Table1Config = field(default_factory=Table1Config)
    wave: WaveConfig = field(default_factory=WaveConfig)
    timing: TimingConfig = field(default_factory=TimingConfig)
    delay: DelayConfig = field(default_factory=DelayConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)

    def __post_init__(self) -> None:
        n = round(self.timing.duration_s / self.timing.dt_s)
        if n > MAX_TICKS:
            raise ScenarioError(
                f"timing.duration_s: {self.timing.duration_s:g} s at ΔT = {self.timing.dt_s:g} s is "
                f"{n} ticks, more than {MAX_TICKS}")
        need = ceil_ticks(self.delay.tf_s, self.dt_ns)
        if self.delay.playout_ticks is not None and self.delay.playout_ticks < need:
            raise ScenarioError(
                f"delay.playout_ticks = {self.delay.playout_ticks} is less than Tf/ΔT = {need}: "
                f"every packet would arrive after its slot")
        check_history(self, self.round_trip_ticks)
        if self.controller.plant_rate_guard and self.slave.plant != "mujoco" and self.slave.robot == "model":
            raise ScenarioError("controller.plant_rate_guard: the guard runs at the plant's own steps, and the "
                                f"built-in slave plant (slave.plant = {self.slave.plant}) has none within a tick; "
                                "set slave.plant = mujoco, or slave.robot = external for a robot that runs it")
        if self.operator.excitation == "live" and self.master.device != "model":
            raise ScenarioError("operator.excitation = live drives the built-in hand model (master.device = "
                                "model); with an external device the person holds the device (docs/devices.md)")

    # -- derived integer timing (all time on the grid is integer nanoseconds) --
    @property
    def dt_ns(self) -> int:
        return round(self.timing.dt_s * 1e9)

    @property
    def n_ticks(self) -> int:
        """Number of ticks in the run, ``round(duration / ΔT)``."""
        return max(1, round(self.timing.duration_s / self.timing.dt_s))

    @property
    def playout_ticks(self) -> int:
        """D: the slave applies packet n at its tick n + D (docs/design.md §1.2)."""
        if self.delay.playout_ticks is not None:
            return self.delay.playout_ticks
        return ceil_ticks(self.delay.tf_s, self.dt_ns)

    @property
    def R1_per_tick(self) -> float:
        """The random-walk covariance of one tick, ``R1_per_s·ΔT``, as the decimal product of the two settings.

        Exact decimal arithmetic, so that 1e-5 /s at 0.01 s is the 1e-7 of eq. (17)'s per-tick
        reading to the last bit (the binary product is one unit in the last place off).
        """
        return float(Decimal(repr(self.estimator.R1_per_s)) * Decimal(repr(self.timing.dt_s)))

    def _or_default(self, value: Any, name: str) -> Any:
        """A controller option as set, or, unset (``None``), the controller's own default (``ControllerSpec``)."""
        return getattr(catalog.info(self.controller.name), name) if value is None else value

    @cached_property
    def excitation(self) -> Excitation:
        """The operator's command (:mod:`tdpc_net.excitation`); a trajectory's file is read here, once."""
        try:
            return excitation_from_operator(self.operator)
        except ExcitationError as exc:
            raise ScenarioError(str(exc)) from None

    @property
    def stiffness(self) -> StiffnessSchedule:
        """The environment's K tick by tick (``environment.K_steps``)."""
        return StiffnessSchedule(self.environment.K, self.environment.K_steps, self.dt_ns)

    @property
    def limits(self) -> Limits:
        """The caps, force limit and loop guard the controller runs with (:mod:`tdpc_net.limits`)."""
        c = self.controller
        gain = self._or_default(c.loop_gain_max, "loop_gain_max")
        if self._or_default(c.derived_caps, "derived_caps"):
            env = environment_model(self.environment).with_K(self.stiffness.K_max)
            ex = self.excitation
            return derived_limits(force_scale_N=env.force_scale_N(ex.peak_x_m, ex.peak_mps),
                                  amplitude_mps=ex.peak_mps, loop_gain_max=gain)
        return Limits(f_max_N=self.predictor.f_max_N, f_pc_max_N=c.f_pc_max_N,
                      v_pc_max_mps=c.v_pc_max_mps, loop_gain_max=gain)

    @property
    def alpha_s_cutoff_hz(self) -> float:
        """The cutoff of the low-pass on α_s: ``table1.alpha_s_cutoff_hz``, or the controller's default."""
        return self._or_default(self.table1.alpha_s_cutoff_hz, "alpha_s_cutoff_hz")

    @property
    def exact_port_energy(self) -> bool:
        """Whether the TDPN ledgers count the exact held-command energy (:mod:`tdpc_net.port_energy`)."""
        return counts_exactly(self._or_default(self.controller.port_energy, "port_energy"),
                              b_Nspm=self.operator.B_h, K=self.environment.K,
                              B=self.environment.B, dt_s=self.timing.dt_s)

    @property
    def round_trip_ticks(self) -> int:
        """k = D + ceil(Tb/ΔT): the prediction horizon under constant delays."""
        return self.playout_ticks + ceil_ticks(self.delay.tb_s, self.dt_ns)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Scenario":
        """Return a copy with dotted keys (``slave.Kp``) replaced, validated."""
        data = to_dict(self)
        for key, value in overrides.items():
            key = RENAMED.get(key, key)
            if key in CONVERTED:                   # an old key: its new one follows from it
                new_section, _, new_name = CONVERTED[key][0].partition(".")
                data[new_section].pop(new_name, None)
            section, _, name = key.partition(".")
            if section not in data or not name:
                raise ScenarioError(f"unknown key {key!r}: sections are {', '.join(data)}")
            if name not in data[section] and key not in CONVERTED:
                raise ScenarioError(
                    f"unknown key {key!r}: [{section}] has {', '.join(data[section])}")
            data[section][name] = value
        return from_dict(data)


def check_history(scenario: Scenario, round_trip_ticks: int) -> None:
    """Raise if the master's slot history cannot hold a round trip of that many ticks."""
    need = round_trip_ticks + 8
    if need > scenario.predictor.history_ticks:
        raise ScenarioError(
            f"predictor.history_ticks = {scenario.predictor.history_ticks} is too short for a round "
            f"trip of {round_trip_ticks} ticks at ΔT = {scenario.timing.dt_s:g} s; set it to at least {need}")


def ceil_ticks(duration_s: float, dt_ns: int) -> int:
    """Whole ticks needed to cover a duration, robust to float noise (0.2/0.01)."""
    d_ns = round(duration_s * 1e9)
    return -(-d_ns // dt_ns)


_SECTIONS: dict[str, Any] = {f.name: f.default_factory for f in fields(Scenario)}


def to_dict(scenario: Scenario) -> dict[str, dict[str, Any]]:
    """The scenario as nested plain data (TOML/JSON-ready)."""
    return {name: {f.name: getattr(getattr(scenario, name), f.name)
                   for f in fields(getattr(scenario, name))}
            for name in _SECTIONS}


#: keys that moved to a section of their own: a scenario file (or a recording's scenario)
#: written before still reads, and ``--set`` takes the old names too
RENAMED = {"controller.alpha_s_cutoff_hz": "table1.alpha_s_cutoff_hz",
           "controller.wave_b_Nspm": "wave.b_Nspm",
           "controller.wave_filter_hz": "wave.filter_hz"}


def _R1_per_s(R1: Any, data: Mapping[str, Any]) -> Any:
    """The rate of an old per-tick ``estimator.R1`` at the ΔT of the same scenario (decimal, exact)."""
    timing = data.get("timing")
    dt = timing.get("dt_s", TimingConfig.dt_s) if isinstance(timing, Mapping) else TimingConfig.dt_s
    for key, v in (("estimator.R1", R1), ("timing.dt_s", dt)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ScenarioError(f"{key}: expected a finite number ≥ 0, got {v!r}")
    if dt <= 0:
        raise ScenarioError(f"timing.dt_s: must be > 0, got {dt!r}")
    return float(Decimal(repr(float(R1))) / Decimal(repr(float(dt))))


#: old keys whose value converts to a new key: old → (new, conversion(value, scenario data))
CONVERTED = {"estimator.R1": ("estimator.R1_per_s", _R1_per_s),
             # the absolute tolerance of before is the floor of the relative bound
             "metrics.passive_tolerance_J": ("metrics.passive_floor_J", lambda v, data: v)}


def _renamed(data: Mapping[str, Any], source: str) -> dict[str, Any]:
    """``data`` with the keys of :data:`RENAMED` moved, and those of :data:`CONVERTED` converted."""
    out = {name: (dict(v) if isinstance(v, Mapping) else v) for name, v in data.items()}
    for old, (new, convert) in CONVERTED.items():
        old_s, old_k = old.split(".")
        new_s, new_k = new.split(".")
        if isinstance(out.get(old_s), dict) and old_k in out[old_s]:
            if new_k in out[old_s]:
                raise ScenarioError(f"{source}: give {new} or the older {old}, not both")
            try:
                out[new_s][new_k] = convert(out[old_s].pop(old_k), out)
            except ScenarioError as exc:
                raise ScenarioError(f"{source}: {exc}") from None
    for old, new in RENAMED.items():
        old_s, old_k = old.split(".")
        new_s, new_k = new.split(".")
        if isinstance(out.get(old_s), dict) and old_k in out[old_s]:
            target = out.setdefault(new_s, {})
            if not isinstance(target, dict) or new_k in target:
                raise ScenarioError(f"{source}: {old} and {new} are the same key (renamed); give {new} only")
            target[new_k] = out[old_s].pop(old_k)
    return out


def from_dict(data: Mapping[str, Any], *, source: str = "scenario") -> Scenario:
    """Build a validated scenario from nested data; missing keys keep defaults."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: expected a table of sections")
    data = _renamed(data, source)
    sections = {}
    for name, value in data.items():
        if name not in _SECTIONS:
            raise ScenarioError(
                f"{source}: unknown section [{name}]; sections are {', '.join(_SECTIONS)}")
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{source}: [{name}] must be a table, got {value!r}")
        cls = _SECTIONS[name]
        known = {f.name for f in fields(cls)}
        for key in value:
            if key not in known:
                raise ScenarioError(
                    f"{source}: unknown key '{name}.{key}'; [{name}] has {', '.join(sorted(known))}")
        try:
            sections[name] = cls(**value)
        except ScenarioError as exc:
            raise ScenarioError(f"{source}: {exc}") from None
    return Scenario(**sections)


def shipped() -> list[str]:
    """The names of the scenarios that ship with the package (``tdpc-net scenarios``), sorted."""
    return sorted(r.name.removesuffix(".toml") for r in resources.files("tdpc_net.scenarios").iterdir()
                  if r.name.endswith(".toml"))


def scenario_path(path_or_name: str | Path) -> Path:
    """A shipped scenario's file by name (``wall-contact``), or else the file given.

    A shipped name is looked up first, as for delay profiles; anything else must be an existing file.
    """
    name = str(path_or_name)
    if name in shipped():
        return Path(str(resources.files("tdpc_net.scenarios") / f"{name}.toml"))
    path = Path(path_or_name)
    if not path.is_file():
        what = "is a folder, not a scenario file" if path.is_dir() else "no such file"
        raise ScenarioError(f"unknown scenario {name!r}: not a shipped scenario ({', '.join(shipped())}) "
                            f"and {what}")
    return path


def description(path_or_name: str | Path) -> str:
    """The top-level ``description`` of a scenario file ("" when it has none)."""
    data = read_toml(scenario_path(path_or_name), ScenarioError, "scenario file")
    text = data.get("description", "")
    return text if isinstance(text, str) else ""


def load(path_or_name: str | Path) -> Scenario:
    """Load a shipped scenario by name, or a scenario TOML file; errors name the file and the key.

    A top-level ``description = "…"`` is the file's one line for ``tdpc-net scenarios``.
    A relative ``operator.trajectory_csv`` or ``slave.mujoco_model`` file is relative to the scenario
    file's folder (a shipped model's name stays a name).
    """
    path = scenario_path(path_or_name)
    data = read_toml(path, ScenarioError, "scenario file")
    text = data.pop("description", "")
    if not isinstance(text, str):
        raise ScenarioError(f"{path}: description: expected a string, got {text!r}")
    op = data.get("operator")
    if isinstance(op, dict) and isinstance(op.get("trajectory_csv"), str):
        op["trajectory_csv"] = str((path.parent / op["trajectory_csv"]).resolve())
    slave = data.get("slave")
    if isinstance(slave, dict) and isinstance(slave.get("mujoco_model"), str) and slave["mujoco_model"].endswith(".xml"):
        slave["mujoco_model"] = str((path.parent / slave["mujoco_model"]).resolve())
    return from_dict(data, source=str(path))


def parse_override(text: str) -> tuple[str, Any]:
    """Parse one ``section.key=value`` command-line override.

    The value is read as a TOML value (``40``, ``1e-3``, ``inf``, ``true``,
    ``[0, 0, 0, 0, 0, 0]``, ``"tdpa"``); a bare word that is not TOML is taken
    as a string, so ``controller.name=tdpa`` works unquoted.
    """
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key or not raw:
        raise ScenarioError(f"--set {text!r}: expected section.key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def paper_default_path() -> Path:
    """The shipped scenario file that spells out the defaults (package data)."""
    return Path(str(resources.files("tdpc_net.scenarios") / "paper.toml"))


def describe() -> list[tuple[str, Any, str, str]]:
    """(key, default, unit, doc) for every field: the docs' parameter table."""
    rows = []
    for name, cls in _SECTIONS.items():
        for f in fields(cls):
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[operator]
            rows.append((f"{name}.{f.name}", default, f.metadata.get("unit", ""),
                         f.metadata.get("doc", "")))
    return rows


__all__ = ["Scenario", "ScenarioError", "CONTROLLERS", "load", "shipped", "scenario_path", "description", "from_dict", "to_dict",
           "parse_override", "paper_default_path", "describe", "ceil_ticks", "replace"]
