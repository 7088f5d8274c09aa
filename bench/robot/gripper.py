"""Parallel-jaw gripper as in Jacquard: 10 cm max opening, selectable jaw size, prismatic
fingers coupled by an equality (one actuator, like a real single-motor gripper), and a
force-limited position servo so that closing stops at the contact force.

Gripper frame: origin at the fingertip centre point (between the fingers, at the tips),
z along the approach direction (into the object), x along the opening axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bench.scene import ROBOT_CONAFFINITY, ROBOT_CONTYPE

JAW_SIZES = (0.01, 0.02, 0.03, 0.04, 0.06)  # Jacquard's jaw sizes, metres



@dataclass(frozen=True)
class GripperConfig:
    max_opening: float = 0.10
    jaw: float = 0.02
    finger_thickness: float = 0.012
    finger_length: float = 0.06
    palm_height: float = 0.03
    close_force: float = 40.0  # N, the actuator's force limit: the squeeze once in contact
    finger_kp: float = 2000.0  # N/m
    close_target: float = -0.02  # closing aims past fully closed, so the squeeze saturates at close_force
    finger_friction: tuple[float, float, float] = (1.0, 0.01, 0.0001)
    opening_margin: float = 0.01  # open this much wider than the grasp before the approach
    mass: float = 0.6  # kg, palm; each finger 0.05 kg

    @property
    def length(self) -> float:
        """From the mounting face of the palm to the fingertips."""
        return self.palm_height + self.finger_length


def add_gripper(parent: mujoco.MjsBody, spec: mujoco.MjSpec, cfg: GripperConfig,
                pos: list[float] | None = None, quat: list[float] | None = None) -> mujoco.MjsBody:
    """Add the gripper under `parent`; `pos`/`quat` place the gripper frame (the TCP)."""
    grip = parent.add_body(name="gripper", pos=pos or [0, 0, 0], quat=quat or [1, 0, 0, 0])
    grip.gravcomp = 1.0
    half_span = cfg.max_opening / 2 + cfg.finger_thickness
    grip.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_BOX,
                         size=[half_span, max(cfg.jaw, 0.02) / 2 + 0.005, cfg.palm_height / 2],
                         pos=[0, 0, -cfg.finger_length - cfg.palm_height / 2], mass=cfg.mass,
                         rgba=[0.25, 0.25, 0.28, 1], contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY)
    grip.add_site(name="tcp", pos=[0, 0, 0], size=[0.004, 0.004, 0.004], rgba=[1, 0, 0, 1], group=4)
    for side, sign in (("left", -1.0), ("right", 1.0)):
        finger = grip.add_body(name=f"finger_{side}", pos=[0, 0, 0])
        finger.gravcomp = 1.0
        finger.add_joint(name=f"finger_{side}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[sign, 0, 0],
                         range=[0, cfg.max_opening / 2], damping=5.0, armature=0.01)
        g = finger.add_geom(name=f"finger_{side}", type=mujoco.mjtGeom.mjGEOM_BOX,
                            size=[cfg.finger_thickness / 2, cfg.jaw / 2, cfg.finger_length / 2],
                            pos=[sign * cfg.finger_thickness / 2, 0, -cfg.finger_length / 2], mass=0.05,
                            rgba=[0.7, 0.7, 0.75, 1], contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY,
                            condim=4)
        g.friction = list(cfg.finger_friction)
    eq = spec.add_equality(name="finger_coupling", type=mujoco.mjtEq.mjEQ_JOINT)
    eq.name1, eq.name2 = "finger_right", "finger_left"
    eq.data = [0.0, 1.0] + [0.0] * (len(eq.data) - 2)  # q_right = q_left
    eq.solref = [0.004, 1.0]  # stiff: a real gripper's linkage does not give under load
    act = spec.add_actuator(name="fingers", target="finger_left", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=cfg.finger_kp, dampratio=1.0)
    act.ctrlrange = [cfg.close_target, cfg.max_opening / 2]
    act.forcerange = [-cfg.close_force, cfg.close_force]
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return grip


@dataclass
class GripperHandles:
    """Indices into a compiled model for the gripper."""

    finger_qpos: tuple[int, int]
    actuator: int
    finger_geoms: tuple[int, int]
    robot_geoms: np.ndarray
    tcp_site: int

    @staticmethod
    def from_model(model: mujoco.MjModel) -> GripperHandles:
        def jadr(name: str) -> int:
            return int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)])

        geom = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
        robot = np.flatnonzero(model.geom_contype == ROBOT_CONTYPE)
        return GripperHandles(
            finger_qpos=(jadr("finger_left"), jadr("finger_right")),
            actuator=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "fingers"),
            finger_geoms=(geom("finger_left"), geom("finger_right")),
            robot_geoms=robot,
            tcp_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp"),
        )

    def opening(self, data: mujoco.MjData) -> float:
        return float(data.qpos[self.finger_qpos[0]] + data.qpos[self.finger_qpos[1]])
