"""UR5 arm authored from Universal Robots' published kinematics and masses.

DH parameters (UR5, classic): d1=0.089159, a2=-0.425, a3=-0.39225, d4=0.10915,
d5=0.09465, d6=0.0823. The chain below places the joints as the manufacturer's frames do
(shoulder offset 0.13585, elbow offset -0.1197, wrist-1 offset 0.093; 0.13585 - 0.1197 +
0.093 = d4). Link masses 3.7, 8.393, 2.275, 1.219, 1.219, 0.1879 kg; joint torque limits
150 Nm (base, shoulder, elbow) and 28 Nm (wrists); joint range +-2pi (elbow +-pi).
Collision shapes are capsules. Joints are position-servoed with gravity compensation,
as a UR controller tracks joint trajectories. IK is damped least squares on the TCP site.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from bench.sim.robot.base import index_of
from bench.sim.robot.gripper import GripperConfig, add_gripper
from bench.sim.scene import ROBOT_CONAFFINITY, ROBOT_CONTYPE

BASE_POS = (0.0, -0.62, 0.0)  # beside the table edge (y = -0.5), out of the camera's view
JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
# Tucked pose: wrist over y = -0.3..-0.45, above the table, outside the top camera's view.
HOME = np.array([math.pi / 2, -2.0, 2.2, -1.77, -math.pi / 2, 0.0])
_Y90 = [math.cos(math.pi / 4), 0, math.sin(math.pi / 4), 0]  # rpy (0, pi/2, 0)


def _capsule(body: mujoco.MjsBody, a: list[float], b: list[float], r: float, mass: float) -> None:
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=a + b, size=[r, 0, 0], mass=mass,
                  rgba=[0.6, 0.65, 0.7, 1], contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY)


class UR5:
    name = "ur5"

    def __init__(self) -> None:
        self._qadr: np.ndarray | None = None
        self._dadr: np.ndarray | None = None
        self.actuators: slice | np.ndarray | None = None  # the arm's entries of data.ctrl
        self._site = -1
        self._lo = self._hi = None
        self._ik_data: mujoco.MjData | None = None

    def build(self, spec: mujoco.MjSpec, gripper: GripperConfig) -> None:
        base = spec.worldbody.add_body(name="ur5_base", pos=list(BASE_POS))
        base.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.075, 0.045, 0], pos=[0, 0, 0.045], mass=4.0,
                      rgba=[0.3, 0.3, 0.35, 1], contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY)
        # (body, parent, pos, quat, axis, mass, capsule from, capsule to, radius)
        links = [
            ("shoulder", [0, 0, 0.089159], [1, 0, 0, 0], [0, 0, 1], 3.7, [0, 0, -0.04], [0, 0.13585, 0], 0.06),
            ("upper_arm", [0, 0.13585, 0], _Y90, [0, 1, 0], 8.393, [0, 0, 0], [0, 0, 0.425], 0.054),
            ("forearm", [0, -0.1197, 0.425], [1, 0, 0, 0], [0, 1, 0], 2.275, [0, 0, 0], [0, 0, 0.39225], 0.04),
            ("wrist_1", [0, 0, 0.39225], _Y90, [0, 1, 0], 1.219, [0, 0, 0], [0, 0.093, 0], 0.04),
            ("wrist_2", [0, 0.093, 0], [1, 0, 0, 0], [0, 0, 1], 1.219, [0, 0, 0], [0, 0, 0.09465], 0.04),
            ("wrist_3", [0, 0, 0.09465], [1, 0, 0, 0], [0, 1, 0], 0.1879, [0, 0, 0], [0, 0.0823, 0], 0.04),
        ]
        parent = base
        for (name, pos, quat, axis, mass, a, b, r), joint in zip(links, JOINTS):
            body = parent.add_body(name=name, pos=pos, quat=quat)
            body.gravcomp = 1.0
            rng = [-math.pi, math.pi] if joint == "elbow" else [-2 * math.pi, 2 * math.pi]
            body.add_joint(name=joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, range=rng,
                           armature=0.1, damping=1.0)
            _capsule(body, a, b, r, mass)
            parent = body
        # Flange at the end of wrist 3, its z pointing out of the flange (wrist 3's +y).
        flange = parent.add_body(name="flange", pos=[0, 0.0823, 0], quat=[math.cos(-math.pi / 4), math.sin(-math.pi / 4), 0, 0])
        add_gripper(flange, spec, gripper, pos=[0, 0, gripper.length])
        for joint in JOINTS:
            big = joint in ("shoulder_pan", "shoulder_lift", "elbow")
            act = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            # Stiff position loops: the squeeze on a slanted face must not push the TCP away.
            act.set_to_position(kp=30000.0 if big else 4000.0, dampratio=1.0)
            limit = 150.0 if big else 28.0
            act.forcerange = [-limit, limit]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE

    def bind(self, model: mujoco.MjModel) -> None:
        jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in JOINTS]
        self._qadr = np.array([model.jnt_qposadr[j] for j in jids])
        self._dadr = np.array([model.jnt_dofadr[j] for j in jids])
        self.actuators = index_of([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in JOINTS])
        self._lo = np.array([model.jnt_range[j][0] for j in jids])
        self._hi = np.array([model.jnt_range[j][1] for j in jids])
        self._site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        self._ik_data = mujoco.MjData(model)

    def home(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        data.qpos[self._qadr] = HOME
        self.apply(data, HOME)
        return HOME.copy()

    def apply(self, data: mujoco.MjData, target: np.ndarray) -> None:
        data.ctrl[self.actuators] = target

    def teleport(self, data: mujoco.MjData, target: np.ndarray) -> None:
        data.qpos[self._qadr] = target
        self.apply(data, target)

    def tcp_pose(self, model: mujoco.MjModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = self._ik_data
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(model, d)
        return d.site_xpos[self._site].copy(), d.site_xmat[self._site].reshape(3, 3).copy()

    def solve(self, model: mujoco.MjModel, position: np.ndarray, rotation: np.ndarray,
              seed: np.ndarray, tol_pos: float = 1e-3, tol_rot: float = 1e-2, iters: int = 200) -> np.ndarray | None:
        """Levenberg-Marquardt from `seed`. The pose turned half a turn about the approach
        axis is the same parallel grasp: the one nearer the seed's orientation is tried
        first (so the wrist never spins half a turn between waypoints), the other if it fails."""
        flipped = rotation @ np.diag([-1.0, -1.0, 1.0])
        _, R_seed = self.tcp_pose(model, seed)
        order = (rotation, flipped) if np.trace(R_seed.T @ rotation) >= np.trace(R_seed.T @ flipped) else (flipped, rotation)
        for target_rot in order:
            q = self._dls(model, position, target_rot, seed.copy(), tol_pos, tol_rot, iters)
            if q is not None:
                return q
        return None

    def _error(self, model: mujoco.MjModel, q: np.ndarray, position: np.ndarray,
               rotation: np.ndarray) -> np.ndarray:
        d = self._ik_data
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(model, d)
        M = rotation @ d.site_xmat[self._site].reshape(3, 3).T
        # the rotation vector of M for small errors (= 0.5 * sum_i r_i x t_i), without np.cross
        e_rot = 0.5 * np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
        return np.concatenate([position - d.site_xpos[self._site], e_rot])

    def _dls(self, model: mujoco.MjModel, position: np.ndarray, rotation: np.ndarray, q: np.ndarray,
             tol_pos: float, tol_rot: float, iters: int) -> np.ndarray | None:
        """Levenberg-Marquardt: the damping grows when a step does not reduce the error,
        which keeps it stable near the wrist singularity."""
        d = self._ik_data
        jacp = np.zeros((3, model.nv))
        jacr = np.zeros((3, model.nv))
        lam = 1e-2
        err = self._error(model, q, position, rotation)
        for _ in range(iters):
            if _norm(err[:3]) < tol_pos and _norm(err[3:]) < tol_rot:
                return q
            mujoco.mj_comPos(model, d)
            mujoco.mj_jacSite(model, d, jacp, jacr, self._site)
            J = np.vstack([jacp[:, self._dadr], jacr[:, self._dadr]])
            dq = np.linalg.solve(J.T @ J + lam * _EYE6, J.T @ err)
            q_new = np.clip(q + dq, self._lo, self._hi)
            err_new = self._error(model, q_new, position, rotation)
            if _norm(err_new) < _norm(err):
                q, err, lam = q_new, err_new, max(lam * 0.5, 1e-4)
            else:
                lam *= 4.0
                self._error(model, q, position, rotation)  # restore kinematics at q for the Jacobian
                if lam > 1e4:
                    return None
        return None


_EYE6 = np.eye(6)


def _norm(v: np.ndarray) -> float:
    """np.linalg.norm of a 1-D float vector, computed as it computes it (the square root of
    v.dot(v)), without its argument handling: the IK calls it 14,000 times in 40 trials."""
    return math.sqrt(v.dot(v))
