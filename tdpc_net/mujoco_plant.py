"""The slave arm and what it touches as a MuJoCo model: the built-in plant's interface on a physics engine.

With ``[slave] plant = "mujoco"`` the slave core steps a MuJoCo model instead of
the exact maps of :mod:`tdpc_net.slave_plant`: one actuated slide joint is the arm,
and whatever the model puts against it — the joint's own stiffness and damping
(``mujoco-spring``), a compliant block (``mujoco-contact``, ``mujoco-wrist``) — is the environment.
Per tick, with ``v_sd`` held, the arm's velocity loop runs at MuJoCo's own
timestep (the model's ``<option timestep>``):

    u = K_p (v_sd − v_s) + K_i ξ,  ξ̇ = v_sd − v_s      (applied on the joint, held over a step)
    f_s = −(qfrc_passive + qfrc_constraint)             (what the model pushes back with)

or, where the model has a force sensor — a slide joint named ``wrist`` in a body
below the arm's, whose stiffness and damping are the sensor's compliance —
``f_s = qfrc_passive`` of that joint: the force the sensor's spring carries from
the tip that touches to the arm (``mujoco-wrist``; docs/scenarios.md says why it
matters: MuJoCo's constraint force on a rigid arm answers the arm's own actuator
force within a step, a sensor's force only through its deflection);
and the tick's slave-port energy is ``v_sd·∫ f_s dt``, the integral summed over the
steps, each step's force as MuJoCo's (semi-implicit) Euler step computed it at the
step's start with the step's applied force (the models set ``integrator="Euler"``:
its forces are those of one state, which RK4's last stage's are not).  The arm's
mass is the scenario's (``slave.mass_kg``), and for a spring model the joint's
stiffness and damping are the scenario's ``environment.K`` and ``B``, so that the
MuJoCo run and the built-in one are the same system, integrated two ways
(docs/scenarios.md: the cross-check).  MuJoCo is an optional extra
(``tdpc-net[mujoco]``); without it a MuJoCo scenario stops with a message naming it.
"""

from __future__ import annotations

import logging
import math
from importlib import resources
from pathlib import Path
from typing import Any

from .scenario import EnvironmentConfig, ScenarioError, SlaveConfig

#: the optional extra that installs MuJoCo
EXTRA = "mujoco"
#: the models that ship with the package (``slave.mujoco_model``), in tdpc_net/scenarios/
SHIPPED = ("mujoco-spring", "mujoco-contact", "mujoco-wrist")
#: the joint that is the arm
JOINT = "slide"
#: the joint that is a force sensor between the arm and what touches, if the model has one
SENSOR_JOINT = "wrist"
#: halvings of a step's setpoint the plant-rate guard tries (its fraction to 2⁻¹⁴)
GUARD_BISECTIONS = 14

log = logging.getLogger(__name__)


class MissingMujoco(ScenarioError):
    """MuJoCo is not installed; the text names the extra."""


def model_path(name_or_path: str) -> Path:
    """A shipped model by name, or an XML file."""
    if name_or_path in SHIPPED:
        return Path(str(resources.files("tdpc_net.scenarios") / f"{name_or_path}.xml"))
    path = Path(name_or_path)
    if not path.is_file():
        raise ScenarioError(f"slave.mujoco_model = {name_or_path!r}: neither a shipped model "
                            f"({', '.join(SHIPPED)}) nor a file")
    return path


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError as exc:
        raise MissingMujoco(f"slave.plant = mujoco needs MuJoCo: pip install 'tdpc-net[{EXTRA}]'") from exc
    if mujoco.get_mju_user_warning() is None:  # MuJoCo's own handler appends to MUJOCO_LOG.TXT in the cwd
        mujoco.set_mju_user_warning(_engine_warning)
    return mujoco


def _engine_warning(text: str) -> None:
    """MuJoCo's warnings (a model's first non-finite acceleration among them) into this process's log."""
    log.warning("MuJoCo: %s", text)


class MujocoSlavePlant:
    """The slave arm as a MuJoCo slide joint; the interface of :class:`tdpc_net.slave_plant.SlavePlant`."""

    #: it can run the slave port's guard at its own steps (``advance(v_sd, allowance_J)``)
    guards_steps = True

    def __init__(self, slave: SlaveConfig, env: EnvironmentConfig, dt_s: float):
        mj = self._mj = _mujoco()
        if slave.mujoco_model is None:
            raise ScenarioError("slave.mujoco_model: slave.plant = mujoco needs a model "
                                f"({', '.join(SHIPPED)} or an XML file)")
        self.path = model_path(slave.mujoco_model)
        try:
            self.model = mj.MjModel.from_xml_path(str(self.path))
        except ValueError as exc:
            raise ScenarioError(f"slave.mujoco_model: {self.path}: {exc}") from None
        m = self.model
        # a diverging model's state goes non-finite, as the built-in plant's does, and the run reads unstable
        # (docs/scenarios.md): MuJoCo's automatic reset would put the arm back at rest as if nothing had happened
        m.opt.disableflags |= int(mj.mjtDisableBit.mjDSBL_AUTORESET)
        j = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, JOINT)
        if j < 0 or m.jnt_type[j] != mj.mjtJoint.mjJNT_SLIDE:
            raise ScenarioError(f"slave.mujoco_model: {self.path} has no slide joint named {JOINT!r}")
        self.dof = int(m.jnt_dofadr[j])
        self._sensor = self._sensor_dof(j)
        m.body_mass[m.jnt_bodyid[j]] = slave.mass_kg
        self.spring = m.jnt_stiffness[j] > 0.0 or m.dof_damping[self.dof] > 0.0
        if self.spring:                        # the scenario's spring–damper, in MuJoCo's joint
            m.jnt_stiffness[j], m.dof_damping[self.dof] = env.K, env.B
        self._jnt = j
        self.data = mj.MjData(m)
        self.h_s = float(m.opt.timestep)
        self.n_sub = max(1, round(dt_s / self.h_s))
        if abs(self.n_sub * self.h_s - dt_s) > 1e-9 * dt_s:
            raise ScenarioError(f"slave.mujoco_model: its timestep {self.h_s:g} s does not divide ΔT = {dt_s:g} s")
        self.kp, self.ki = slave.Kp, slave.Ki
        self.K = env.K
        self.dt_s = dt_s
        self.xi = 0.0
        self.E_s_cont_J = 0.0
        self.E_out_J = 0.0              #: the port's outputs, each tick's net work where it is > 0
        self.work_J = 0.0               #: the port's work over the last tick
        self.n_cut_steps = 0            #: steps whose setpoint the plant-rate guard cut
        self._cut = False               # the guard cut a step of the last tick
        self.impulse_Ns = 0.0           #: ∫ f_s dt over the last tick
        self.n_contacts = 0             #: contacts at the current instant
        self.diverged = False           #: the model's state has gone non-finite
        mj.mj_forward(m, self.data)

    def _sensor_dof(self, arm: int) -> int | None:
        """The ``wrist`` joint's dof: a slide joint along the arm's axis in a body below the arm's (or None)."""
        mj, m = self._mj, self.model
        w = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, SENSOR_JOINT)
        if w < 0:
            return None
        body, arm_body = int(m.jnt_bodyid[w]), int(m.jnt_bodyid[arm])
        below = body != arm_body and any(b == arm_body for b in self._ancestors(body))
        if m.jnt_type[w] != mj.mjtJoint.mjJNT_SLIDE or not below or not (m.jnt_axis[w] == m.jnt_axis[arm]).all():
            raise ScenarioError(f"slave.mujoco_model: {self.path}: joint {SENSOR_JOINT!r} must be a slide joint "
                                f"along the arm's axis in a body below the arm's (the force sensor)")
        return int(m.jnt_dofadr[w])

    def _ancestors(self, body: int) -> list[int]:
        out, m = [], self.model
        while body > 0:
            body = int(m.body_parentid[body])
            out.append(body)
        return out

    @property
    def x_s(self) -> float:
        return float(self.data.qpos[self._jnt])

    @property
    def v_s(self) -> float:
        return float(self.data.qvel[self.dof])

    @property
    def f_s_N(self) -> float:
        """What the model pushes back on the arm with (or what its force sensor reads), at the current instant."""
        d, i = self.data, self.dof
        if self._sensor is not None:
            return float(d.qfrc_passive[self._sensor])
        return -float(d.qfrc_passive[i] + d.qfrc_constraint[i])

    @property
    def in_contact(self) -> bool:
        return self.spring or self.data.ncon > 0

    def set_K(self, K: float) -> None:
        """A spring model's stiffness from the next tick on; a contact model's is MuJoCo's own."""
        if K != self.K:
            if not self.spring:
                raise ScenarioError("environment.K_steps: a MuJoCo contact model's stiffness is its solref/solimp")
            self.K = K
            self.model.jnt_stiffness[self._jnt] = K

    def advance(self, v_sd_mps: float, allowance_J: float | None = None) -> None:
        """One tick with ``v_sd`` held: the velocity loop at MuJoCo's timestep; ``v_sd·∫ f_s dt`` booked.

        ``allowance_J``: the master's input energy received (``controller.plant_rate_guard``,
        docs/design.md §3.16) — every step's setpoint is then cut so that the port's outputs, this
        tick's net work included, never exceed it (:meth:`_guarded_step`).
        """
        if allowance_J is not None:
            self._advance_guarded(v_sd_mps, allowance_J)
            return
        mj, m, d, i, h, w = self._mj, self.model, self.data, self.dof, self.h_s, self._sensor
        u, kp, ki, xi, impulse = v_sd_mps, self.kp, self.ki, self.xi, 0.0
        for _ in range(self.n_sub):
            v = d.qvel[i]
            d.qfrc_applied[i] = kp * (u - v) + ki * xi
            xi += h * (u - v)
            mj.mj_step(m, d)
            # Euler's step computes the forces once, at its start, with this step's applied force
            impulse += h * (d.qfrc_passive[w] if w is not None else -(d.qfrc_passive[i] + d.qfrc_constraint[i]))
        mj.mj_forward(m, d)                    # the new state's forces: f_s_N at the tick's end
        self.xi = xi
        self.impulse_Ns = float(impulse)
        self._book(u * self.impulse_Ns)
        self._end_tick()

    def _end_tick(self) -> None:
        self.n_contacts = int(self.data.ncon)
        if not self.diverged and not math.isfinite(self.x_s + self.v_s):
            self.diverged = True
            log.warning("MuJoCo model %s diverged at t = %.4f s: its state is non-finite from here",
                        self.path.name, self.data.time)

    def _book(self, work_J: float) -> None:
        """The tick's port work into the continuous ledger and, netted over the tick, the outputs."""
        self.work_J = work_J
        self.E_s_cont_J += work_J
        if work_J > 0.0:                       # the slave took energy: the network's output
            self.E_out_J += work_J

    def held_work_J(self, v_sd_mps: float, impulse_Ns: float) -> float:
        """The port's work over the last tick: ``v_sd·∫ f_s dt``, or, where the guard cut a step's
        setpoint, the steps' own ``Σ v·f_s·h``."""
        return self.work_J if self._cut else v_sd_mps * impulse_Ns

    def _force(self, u: float, v: float, xi: float) -> float:
        """f_s of the coming step with the setpoint ``u``: MuJoCo's forward pass with its applied force."""
        self.data.qfrc_applied[self.dof] = self.kp * (u - v) + self.ki * xi
        self._mj.mj_forward(self.model, self.data)
        return self.f_s_N

    def _advance_guarded(self, v_sd_mps: float, allowance_J: float) -> None:
        """The tick's steps, each with the setpoint :meth:`_guarded_step` leaves; Euler's step integrates the
        forces of the forward pass that chose it, so each step's work ``u·f_s·h`` is exact."""
        mj, m, d, i, h = self._mj, self.model, self.data, self.dof, self.h_s
        xi, impulse, net = self.xi, 0.0, 0.0
        self._cut = False
        for _ in range(self.n_sub):
            v = float(d.qvel[i])
            u, f = self._guarded_step(v_sd_mps, v, xi, allowance_J - self.E_out_J, net)
            xi += h * (u - v)
            mj.mj_Euler(m, d)
            impulse += h * f
            net += u * f * h
        mj.mj_forward(m, d)
        self.xi = xi
        self.impulse_Ns = impulse
        self._book(net)
        self._end_tick()

    def _guarded_step(self, v_sd: float, v: float, xi: float, left_J: float, net_J: float) -> tuple[float, float]:
        """(setpoint, f_s) of one step: ``v_sd``, or the largest fraction of it whose output keeps this tick's
        net work within what is left of the allowance (bisection; 0 always does: no flow, no work)."""
        h = self.h_s
        f = self._force(v_sd, v, xi)
        if net_J + v_sd * f * h <= max(left_J, 0.0, net_J):
            return v_sd, f
        self._cut = True
        self.n_cut_steps += 1
        lo, hi = 0.0, 1.0
        for _ in range(GUARD_BISECTIONS):
            mid = 0.5 * (lo + hi)
            if net_J + mid * v_sd * self._force(mid * v_sd, v, xi) * h <= max(left_J, 0.0, net_J):
                lo = mid
            else:
                hi = mid
        return lo * v_sd, self._force(lo * v_sd, v, xi)
