"""A legged robot's URDF compiled by MuJoCo: a free base, a floor, PD actuators and the contact
sensors the fall predicate reads; the design applied to the compiled model.

- The URDF is read as pybullet reads it: every link stays a body (``fusestatic`` off, so the
  toes are bodies), collision geometry only (visual meshes are dropped), the root link on a
  free joint, no self-collision (pybullet's URDF default), and a robot geom's friction decides
  its contact with the floor (priority 1: the floor's coefficient does not enter, as
  pybullet's product with the plane's 1 does not).
- Each actuated joint gets a position servo written as an affine bias,
  ``tau = kp q* - kp q - kd q'`` clipped to ``max_force``: the explicit PD of the pybullet
  engine, with no control input (the standing pose is a model constant), so a trial's only
  inputs are its disturbance's forces. The default integrator (``euler``) applies it
  explicitly, as pybullet does; ``implicitfast`` would integrate the ``kd`` term implicitly
  (measured less accurate at the experiments' step, docs/engines.md).
- A ``contact`` sensor per non-foot link (matched against the floor) counts its contacts.

State vectors are MuJoCo's ``mjSTATE_FULLPHYSICS`` (time, qpos, qvel); :attr:`LeggedModel.layout`
says where the base and the joints are in it.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
FORCES = mujoco.mjtState.mjSTATE_QFRC_APPLIED | mujoco.mjtState.mjSTATE_XFRC_APPLIED
INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST, "rk4": mujoco.mjtIntegrator.mjINT_RK4}
CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
FLOOR = "floor"
ROBOT_FRICTION = 1.0   # the URDF's lateral_friction of every link


@dataclass(frozen=True)
class StateLayout:
    """Where things are in a full-physics state vector and in a forcing vector (int64 arrays
    for the compiled code): ``time``, ``qpos``/``qvel`` offsets of the free base, each joint's
    ``joint_qpos``/``joint_qvel`` index, and the ``qfrc``/``xfrc`` offsets of a forcing vector."""

    size: int
    time: int
    qpos: int
    qvel: int
    joint_qpos: np.ndarray
    joint_qvel: np.ndarray
    forcing_size: int
    qfrc: int
    xfrc: int


def urdf_spec(urdf_path: str) -> mujoco.MjSpec:
    """The URDF at ``urdf_path`` as a MuJoCo spec: every link a body, collision geometry only,
    the root link on a free joint."""
    root = ET.parse(urdf_path).getroot()
    children = {j.find("child").get("link") for j in root.iter("joint")}
    roots = [link.get("name") for link in root.iter("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise ValueError(f"{urdf_path}: expected one root link, found {roots}")
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", {"meshdir": os.path.dirname(os.path.abspath(urdf_path)), "fusestatic": "false",
                                    "discardvisual": "true"})
    ET.SubElement(root, "link", {"name": "world"})
    base = ET.SubElement(root, "joint", {"name": "floating_base", "type": "floating"})
    ET.SubElement(base, "parent", {"link": "world"})
    ET.SubElement(base, "child", {"link": roots[0]})
    return mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))


class LeggedModel:
    """The compiled robot on its floor. Build with :meth:`load` (the names are known), then
    :meth:`compile` with the links that may touch the ground."""

    def __init__(self, spec: mujoco.MjSpec):
        self.spec = spec
        self.model: mujoco.MjModel | None = None
        bodies = [b for b in spec.bodies if b.name != "world"]
        self.base_link = bodies[0].name
        self.link_names = [b.name for b in bodies[1:]]            # every link but the base
        actuated = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        self.joint_names = [j.name for j in spec.joints if j.type in actuated]

    @classmethod
    def load(cls, urdf_path: str) -> LeggedModel:
        return cls(urdf_spec(urdf_path))

    def compile(self, dt: float, gravity: float, integrator: str, cone: str, feet: Sequence[str],
                noslip_iterations: int = 0) -> mujoco.MjModel:
        """Add the floor, the actuators and the non-foot contact sensors; compile."""
        spec = self.spec
        spec.option.timestep = dt
        spec.option.noslip_iterations = noslip_iterations
        spec.option.gravity = [0.0, 0.0, -gravity]
        spec.option.integrator = INTEGRATORS[integrator]
        spec.option.cone = CONES[cone]
        for geom in spec.geoms:            # robot geoms touch the floor only, with their own friction
            geom.contype, geom.conaffinity, geom.priority = 1, 0, 1
        spec.worldbody.add_geom(name=FLOOR, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
                                friction=[ROBOT_FRICTION, 0.005, 1e-4], contype=0, conaffinity=1)
        for name in self.joint_names:
            act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.gaintype, act.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
            act.gainprm[0] = 0.0
            act.forcelimited, act.forcerange = mujoco.mjtLimited.mjLIMITED_TRUE, [-1.0, 1.0]   # set by the design
        for name in [self.base_link, *self.link_names]:
            if name not in feet:
                sensor = spec.add_sensor(name=f"contact_{name}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                                         objtype=mujoco.mjtObj.mjOBJ_BODY, objname=name,
                                         reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=FLOOR)
                sensor.intprm[0], sensor.intprm[1], sensor.intprm[2] = 1, 0, 1   # data "found", 1 slot
        m = self.model = spec.compile()
        self.data = mujoco.MjData(m)
        self.body_ids = [m.body(n).id for n in [self.base_link, *self.link_names]]
        self.foot_bodies = [m.body(n).id for n in feet]
        self.urdf_mass = m.body_mass.copy()
        self.urdf_inertia = m.body_inertia.copy()
        self.joint_dofs = np.array([m.joint(n).dofadr[0] for n in self.joint_names], dtype=np.int64)
        self.joint_qposadr = np.array([m.joint(n).qposadr[0] for n in self.joint_names], dtype=np.int64)
        self.base_qposadr = int(m.joint("floating_base").qposadr[0])
        self.layout = self._layout(m)
        return m

    def _layout(self, m: mujoco.MjModel) -> StateLayout:
        def size(spec) -> int:
            return mujoco.mj_stateSize(m, spec)

        S = mujoco.mjtState
        base = m.joint("floating_base")
        t, qpos = size(S.mjSTATE_TIME), size(S.mjSTATE_TIME | S.mjSTATE_QPOS)
        joint_qpos = np.array([t + m.joint(n).qposadr[0] for n in self.joint_names], dtype=np.int64)
        joint_qvel = np.array([qpos + m.joint(n).dofadr[0] for n in self.joint_names], dtype=np.int64)
        return StateLayout(size=size(FULL), time=0, qpos=t + base.qposadr[0], qvel=qpos + base.dofadr[0],
                           joint_qpos=joint_qpos, joint_qvel=joint_qvel, forcing_size=size(FORCES), qfrc=0,
                           xfrc=size(S.mjSTATE_QFRC_APPLIED))

    # ---- design -----------------------------------------------------------------------

    def apply_design(self, values: Mapping[str, float], target: np.ndarray) -> None:
        """Masses (``base_mass``, ``mass_scale``; inertia scaled alike), foot friction, joint
        damping and the PD servos (``kp``, ``kd``, ``max_force``, standing pose ``target``)."""
        m = self.model
        scale = np.full(m.nbody, values["mass_scale"])
        base = self.body_ids[0]
        scale[base] = values["base_mass"] * values["mass_scale"] / self.urdf_mass[base]
        m.body_mass[:] = self.urdf_mass * scale
        m.body_inertia[:] = self.urdf_inertia * scale[:, None]
        feet = np.isin(m.geom_bodyid, self.foot_bodies)
        robot = m.geom_bodyid > 0
        m.geom_friction[robot, 0] = np.where(feet[robot], values["foot_friction"], ROBOT_FRICTION)
        m.geom_condim[feet] = 3 if values["foot_friction"] > 0 else 1   # a frictionless contact: normal force only
        m.dof_damping[self.joint_dofs] = values["joint_damping"]
        kp, kd = values["kp"], values["kd"]
        m.actuator_biasprm[:, 0] = kp * np.asarray(target, dtype=float)
        m.actuator_biasprm[:, 1] = -kp
        m.actuator_biasprm[:, 2] = -kd
        m.actuator_forcerange[:] = [-values["max_force"], values["max_force"]]
        mujoco.mj_setConst(m, self.data)     # derived quantities (subtree masses, solver scaling)

    @property
    def total_mass(self) -> float:
        return float(self.model.body_mass.sum())

    def body_masses(self) -> np.ndarray:
        """kg of every body (the world's 0), for the ground shake's inertial forces."""
        return self.model.body_mass.copy()

    # ---- states -----------------------------------------------------------------------

    def get_state(self, data: mujoco.MjData | None = None) -> np.ndarray:
        data = self.data if data is None else data
        state = np.empty(self.layout.size)
        mujoco.mj_getState(self.model, data, state, FULL)
        return state

    def set_state(self, state: np.ndarray, data: mujoco.MjData | None = None) -> mujoco.MjData:
        """Load ``state`` into ``data`` (default: the model's own) with its kinematics."""
        data = self.data if data is None else data
        mujoco.mj_setState(self.model, data, np.asarray(state, dtype=float), FULL)
        mujoco.mj_kinematics(self.model, data)
        return data

    def lowest_point(self, data: mujoco.MjData | None = None) -> float:
        """Lowest z of the robot's collision geometry (kinematics of ``data`` must be current)."""
        m, d = self.model, self.data if data is None else data
        low = np.inf
        for g in range(m.ngeom):
            if m.geom_bodyid[g] == 0:
                continue
            rot, pos, size = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g], m.geom_size[g]
            kind = m.geom_type[g]
            if kind == mujoco.mjtGeom.mjGEOM_MESH:
                mesh = m.geom_dataid[g]
                verts = m.mesh_vert[m.mesh_vertadr[mesh]:m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
                z = (verts @ rot.T)[:, 2].min() + pos[2]
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                z = pos[2] - size[0]
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                z = pos[2] - abs(rot[2, 2]) * size[1] - size[0]
            elif kind == mujoco.mjtGeom.mjGEOM_BOX:
                z = pos[2] - np.abs(rot[2]) @ size
            else:                                   # cylinders, ellipsoids: the bounding sphere
                z = pos[2] - m.geom_rbound[g]
            low = min(low, z)
        return float(low)

    def link_poses_of(self, states: np.ndarray, data: mujoco.MjData) -> np.ndarray:
        """``(T, L, 7)`` world poses ``(x, y, z, qx, qy, qz, qw)`` of the URDF link frames (base
        link first) in each of ``states`` (the kinematics of each, in ``data``)."""
        xpos, xquat = np.empty((len(states), self.model.nbody, 3)), np.empty((len(states), self.model.nbody, 4))
        for i, state in enumerate(states):
            self.set_state(state, data)
            xpos[i], xquat[i] = data.xpos, data.xquat
        pos, quat = xpos[:, self.body_ids], xquat[:, self.body_ids]
        return np.concatenate([pos, quat[..., 1:], quat[..., :1]], axis=-1)

    def servo_torques(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The servos' torques at joint positions and speeds ``(T, joints)``: MuJoCo's affine
        actuator ``b0 + b1 q + b2 q'`` clipped to its force range."""
        m = self.model
        bias = m.actuator_biasprm
        tau = bias[:, 0] + bias[:, 1] * q + bias[:, 2] * qd
        return np.clip(tau, m.actuator_forcerange[:, 0], m.actuator_forcerange[:, 1])

    def link_parents(self) -> list[int]:
        """Each link's parent as an index into ``[base_link, *link_names]`` (-1: the world)."""
        index = {b: i for i, b in enumerate(self.body_ids)}
        return [index.get(int(self.model.body_parentid[b]), -1) for b in self.body_ids]
