"""The gripper without an arm, driven in Cartesian space as in Jacquard's own trials.

Three prismatic joints and a yaw hinge under position servos (gravity compensated): the
camera looks straight down, so every grasp approaches vertically and only yaw is needed.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from bench.sim.robot.base import index_of
from bench.sim.robot.gripper import GripperConfig, add_gripper

PARK = np.array([0.45, 0.0, 0.30, 0.0])  # outside the camera's view cone


class FloatingGripper:
    name = "floating"

    def __init__(self) -> None:
        self._qadr: np.ndarray | None = None
        self.actuators: slice | np.ndarray | None = None  # the arm's entries of data.ctrl

    def build(self, spec: mujoco.MjSpec, gripper: GripperConfig) -> None:
        mount = spec.worldbody.add_body(name="mount", pos=[0, 0, 0])
        mount.gravcomp = 1.0
        for axis, name in (([1, 0, 0], "x"), ([0, 1, 0], "y"), ([0, 0, 1], "z")):
            mount.add_joint(name=f"float_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis, damping=2.0)
        mount.add_joint(name="float_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], damping=0.5,
                        armature=0.01)
        mount.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01], mass=0.3, contype=0, conaffinity=0, group=4)
        # Half a turn about x: the gripper's z (approach) points down.
        add_gripper(mount, spec, gripper, quat=[0, 1, 0, 0])
        # Stiff, as an arm holding a pose is: the squeeze on a slanted face must not push it away.
        for name, kp in (("x", 40000.0), ("y", 40000.0), ("z", 60000.0), ("yaw", 300.0)):
            act = spec.add_actuator(name=f"float_{name}", target=f"float_{name}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=kp, dampratio=1.0)

    def bind(self, model: mujoco.MjModel) -> None:
        names = ["float_x", "float_y", "float_z", "float_yaw"]
        self._qadr = np.array([model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in names])
        self.actuators = index_of([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names])

    def home(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        data.qpos[self._qadr] = PARK
        self.apply(data, PARK)
        return PARK.copy()

    def solve(self, model: mujoco.MjModel, position: np.ndarray, rotation: np.ndarray,
              seed: np.ndarray) -> np.ndarray | None:
        if rotation[2, 2] > -0.99:  # approach must point down: this gripper only yaws
            return None
        yaw = math.atan2(rotation[1, 0], rotation[0, 0])
        # A parallel grasp is the same after half a turn: take the yaw nearest the current one.
        yaw += math.pi * round((seed[3] - yaw) / math.pi)
        return np.array([position[0], position[1], position[2], yaw])

    def apply(self, data: mujoco.MjData, target: np.ndarray) -> None:
        data.ctrl[self.actuators] = target

    def teleport(self, data: mujoco.MjData, target: np.ndarray) -> None:
        data.qpos[self._qadr] = target
        self.apply(data, target)
