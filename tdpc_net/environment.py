"""What the slave touches: the environment's force law, and its stiffness over a run (docs/design.md §3.15).

Three models, selected by ``[environment] model``; ``x`` is the slave position,
``v`` its velocity, ``δ = x − wall_x_m`` the penetration of a wall::

    spring-damper   f = K x + B v                         always in contact (the paper's)
    wall            f = K δ + B v   if δ > 0, else 0      unilateral Kelvin–Voigt
    hunt-crossley   f = max(K δⁿ (1 + α v), 0)  if δ > 0, else 0
                                                          n = exponent, α = damping_s_per_m

The wall is the plain Kelvin–Voigt law inside the wall: leaving it at speed its
damper may pull (f < 0) for the last instants of contact, as the linear model
says; the Hunt–Crossley force vanishes at δ = 0 and never pulls.  Both are
passive: the spring's energy is returned at δ = 0 and the damper only
dissipates.

``K_steps = [[t_s, K], …]`` switches the stiffness at those times (a tumour
under tissue, a hand-over to a stiffer surface): from the first tick at or
after ``t_s`` on, K is the step's.  :class:`StiffnessSchedule` answers "K at
tick m" with the tick given by the caller.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, replace
from typing import Any, Sequence


@dataclass(frozen=True)
class SpringDamper:
    """``f = K x + B v``, in permanent contact: linear, so the slave plant is discretised exactly."""

    K: float
    B: float
    linear = True

    def force_N(self, x_m: float, v_mps: float) -> float:
        return self.K * x_m + self.B * v_mps

    def in_contact(self, x_m: float) -> bool:
        return True

    def with_K(self, K: float) -> "SpringDamper":
        return replace(self, K=K)

    def force_scale_N(self, x_m: float, v_mps: float) -> float:
        """The force of an excursion ``x_m`` at speed ``v_mps``: the derived limits' scale (:mod:`tdpc_net.limits`)."""
        return self.K * x_m + self.B * v_mps


class _Surface:
    """A contact that begins at ``wall_x_m``: no force before it, ``contact_force_N`` beyond it."""

    wall_x_m: float
    K: float
    linear = False

    def contact_force_N(self, x_m: float, v_mps: float) -> float:
        """The law inside, continued across the surface: what an integrator in contact uses."""
        raise NotImplementedError

    def force_N(self, x_m: float, v_mps: float) -> float:
        return self.contact_force_N(x_m, v_mps) if x_m > self.wall_x_m else 0.0

    def in_contact(self, x_m: float) -> bool:
        return x_m > self.wall_x_m

    def with_K(self, K: float) -> Any:
        return replace(self, K=K)          # type: ignore[type-var]   # a frozen dataclass below


@dataclass(frozen=True)
class Wall(_Surface):
    """A unilateral Kelvin–Voigt wall at ``wall_x_m``: free space before it."""

    K: float
    B: float
    wall_x_m: float

    def contact_force_N(self, x_m: float, v_mps: float) -> float:
        return self.K * (x_m - self.wall_x_m) + self.B * v_mps

    def force_scale_N(self, x_m: float, v_mps: float) -> float:
        return self.K * x_m + self.B * v_mps


@dataclass(frozen=True)
class HuntCrossley(_Surface):
    """Hunt–Crossley contact at ``wall_x_m``: ``f = K δⁿ (1 + α v)``, never pulling."""

    K: float
    exponent: float
    damping_s_per_m: float
    wall_x_m: float

    def contact_force_N(self, x_m: float, v_mps: float) -> float:
        """Zero at the surface (δⁿ) and never negative."""
        d = x_m - self.wall_x_m
        f = self.K * d ** self.exponent * (1.0 + self.damping_s_per_m * v_mps) if d > 0.0 else 0.0
        return f if f > 0.0 else 0.0

    def force_scale_N(self, x_m: float, v_mps: float) -> float:
        return self.K * x_m ** self.exponent * (1.0 + self.damping_s_per_m * v_mps)


def from_config(env: Any) -> Any:
    """The model of an ``[environment]`` section (:class:`tdpc_net.scenario.EnvironmentConfig`) at its K."""
    return MODELS[env.model](env)


#: ``environment.model`` → the model with the section's parameters
MODELS = {
    "spring-damper": lambda e: SpringDamper(e.K, e.B),
    "wall": lambda e: Wall(e.K, e.B, e.wall_x_m),
    "hunt-crossley": lambda e: HuntCrossley(e.K, e.exponent, e.damping_s_per_m, e.wall_x_m),
}


class StiffnessSchedule:
    """K by tick: ``K0`` until the first step, then each step's K from the first tick at or after its time.

    Parameters
    ----------
    K0 : the stiffness before any step (``environment.K``).
    steps : ``[(t_s, K), …]``, times increasing.
    dt_ns : ΔT in integer nanoseconds (the step's tick is ``ceil(t_s/ΔT)``, robust to float noise).
    """

    def __init__(self, K0: float, steps: Sequence[tuple[float, float]], dt_ns: int):
        self.ticks = [-(-round(t * 1e9) // dt_ns) for t, _ in steps]
        self.values = [K0] + [K for _, K in steps]
        #: no step: K0 throughout
        self.constant = not self.ticks

    @property
    def K_max(self) -> float:
        return max(self.values)

    def at(self, m: int) -> float:
        """K over tick ``m``."""
        return self.values[bisect_right(self.ticks, m)]
