"""The slave arm and what it touches as a MuJoCo model: the built-in plant's interface on a physics engine.

With ``[slave] plant = "mujoco"`` the slave core steps a MuJoCo model instead of
the exact maps of :mod:`tdpc_net.slave_plant`: one actuated slide joint is the arm,
and whatever the model puts against it — the joint's own stiffness and damping
(``mujoco-spring``), a compliant block (``mujoco-contact``) — is the environment.
Per tick, with ``v_sd`` held, the arm's velocity loop runs at MuJoCo's own
timestep (the model's ``<option timestep>``):

    u = K_p (v_sd − v_s) + K_i ξ,  ξ̇ = v_sd − v_s      (applied on the joint, held over a step)
    f_s = −(qfrc_passive + qfrc_constraint)             (what the model pushes back with)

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

from importlib import resources
from pathlib import Path
from typing import Any

from .port_energy import HeldVelocityWork
from .scenario import EnvironmentConfig, ScenarioError, SlaveConfig

#: the optional extra that installs MuJoCo
EXTRA = "mujoco"
#: the models that ship with the package (``slave.mujoco_model``), in tdpc_net/scenarios/
SHIPPED = ("mujoco-spring", "mujoco-contact")
#: the joint that is the arm
JOINT = "slide"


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
    return mujoco


class MujocoSlavePlant(HeldVelocityWork):
    """The slave arm as a MuJoCo slide joint; the interface of :class:`tdpc_net.slave_plant.SlavePlant`."""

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
        j = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, JOINT)
        if j < 0 or m.jnt_type[j] != mj.mjtJoint.mjJNT_SLIDE:
            raise ScenarioError(f"slave.mujoco_model: {self.path} has no slide joint named {JOINT!r}")
        self.dof = int(m.jnt_dofadr[j])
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
        self.impulse_Ns = 0.0           #: ∫ f_s dt over the last tick
        self.n_contacts = 0             #: contacts at the current instant
        mj.mj_forward(m, self.data)

    @property
    def x_s(self) -> float:
        return float(self.data.qpos[self._jnt])

    @property
    def v_s(self) -> float:
        return float(self.data.qvel[self.dof])

    @property
    def f_s_N(self) -> float:
        """What the model pushes back on the arm with, at the current instant."""
        d, i = self.data, self.dof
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

    def advance(self, v_sd_mps: float) -> None:
        """One tick with ``v_sd`` held: the velocity loop at MuJoCo's timestep; ``v_sd·∫ f_s dt`` booked."""
        mj, m, d, i, h = self._mj, self.model, self.data, self.dof, self.h_s
        u, kp, ki, xi, impulse = v_sd_mps, self.kp, self.ki, self.xi, 0.0
        for _ in range(self.n_sub):
            v = d.qvel[i]
            d.qfrc_applied[i] = kp * (u - v) + ki * xi
            xi += h * (u - v)
            mj.mj_step(m, d)
            # Euler's step computes the forces once, at its start, with this step's applied force
            impulse -= h * (d.qfrc_passive[i] + d.qfrc_constraint[i])
        mj.mj_forward(m, d)                    # the new state's forces: f_s_N at the tick's end
        self.xi = xi
        self.impulse_Ns = float(impulse)
        self.E_s_cont_J += u * self.impulse_Ns
        self.n_contacts = int(d.ncon)
