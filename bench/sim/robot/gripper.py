"""Parallel-jaw gripper as in Jacquard: 10 cm max opening, selectable jaw size, prismatic
fingers coupled by an equality (one actuator, like a real single-motor gripper).

The drive behaves like an electric parallel gripper's screw-and-nut transmission (Robotiq's
two-finger grippers drive their fingers through one), which an object cannot back-drive:
- Until the close command the fingers hold the commanded opening rigidly: both finger joints
  are locked there by their joint limits (`FingerDrive.lock`).
- Closing pushes with a constant force (the squeeze). Every step the inner limit of each
  finger moves in at the closing speed, so a free finger closes at that speed and arrives at
  the object without a slam, and the outer limit follows the finger in (`FingerDrive.step`):
  an object can never push the fingers open again (beyond 1 mm of backlash). They only move
  inwards.
- Only the open command (`FingerDrive.release`) moves them outwards, and at the closing speed:
  the outer limit moves out at `close_speed` up to the stroke, as a position-controlled
  gripper opens. (Freed at once, 250 N flung the 50 g fingers open at metres per second, and
  a finger leaving a squeezed, interlocked object such as the chain dug 2-3 mm into it.)

Numbers (GripperConfig), from the Robotiq 2F-140's specification table (stroke 140 mm, grip
force 10 to 125 N, closing speed 30 to 250 mm/s; the smallest Robotiq two-finger model that
opens to Jacquard's 10 cm): the squeeze is 125 N per finger, the top of its range, and the
fingers close at 125 mm/s each (250 mm/s between the jaws, its top speed). A grip force is
the force with which each jaw presses on the part. The fingers are coupled, so one actuator
force F on one finger squeezes the part with F/2 from each side: the actuator gets twice the
squeeze (tests/test_trials.py measures the contact force).

Gripper frame: origin at the fingertip centre point (between the fingers, at the tips),
z along the approach direction (into the object), x along the opening axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bench.camera import JAW_M, MAX_OPENING_M, px_to_metres
from bench.sim.scene import ROBOT_CONAFFINITY, ROBOT_CONTYPE

JAW_SIZES = (0.01, 0.02, 0.03, 0.04, 0.06)  # Jacquard's jaw sizes, metres
LOCK_SLACK = 1e-4  # m: a locked finger may sit this far inside its commanded opening
# m a closing finger may move back out: a transmission's backlash. Without it the limit would
# freeze the momentary dent of the impact (contacts are stiff, not rigid) and fight the contact.
RATCHET_BACKLASH = 0.001
PAD_SLAB = 0.003  # m: contacts within 1.5 mm of a finger's inner face count as the pad's (add_gripper)


def nearest_jaw_size(jaw_px: float, K: np.ndarray, depth: float) -> float:
    """The one of Jacquard's jaw sizes nearest to a jaw of `jaw_px` pixels at z-depth `depth`."""
    metres = px_to_metres(jaw_px, K, depth)
    return min(JAW_SIZES, key=lambda j: abs(j - metres))


@dataclass(frozen=True)
class GripperConfig:
    max_opening: float = MAX_OPENING_M
    jaw: float = JAW_M
    finger_thickness: float = 0.012
    finger_length: float = 0.06
    palm_height: float = 0.03
    squeeze: float = 125.0  # N per finger: Robotiq 2F-140's maximum grip force
    close_speed: float = 0.125  # m/s per finger: 2F-140's 250 mm/s between the jaws
    # The fingers open this much wider than the grasp's opening before the approach (5 mm a
    # side): the opening is measured on the depth image, quantised to a pixel (1.8 mm at the
    # table) on each edge, so a grasp planned exactly at the object's width would land a
    # finger on its edge. A grasp narrower than the object by more than this cannot straddle it.
    opening_margin: float = 0.01
    mass: float = 0.6  # kg, palm; each finger 0.05 kg

    @property
    def length(self) -> float:
        """From the mounting face of the palm to the fingertips."""
        return self.palm_height + self.finger_length

    @property
    def actuator_force(self) -> float:
        """The coupled fingers split one actuator force: each squeezes with half of it."""
        return 2.0 * self.squeeze



def add_gripper(parent: mujoco.MjsBody, spec: mujoco.MjSpec, cfg: GripperConfig,
                pos: list[float] | None = None, quat: list[float] | None = None) -> mujoco.MjsBody:
    """Add the gripper under `parent`; `pos`/`quat` place the gripper frame (the TCP)."""
    grip = parent.add_body(name="gripper", pos=pos or [0, 0, 0], quat=quat or [1, 0, 0, 0])
    grip.gravcomp = 1.0
    half_span = cfg.max_opening / 2 + cfg.finger_thickness
    grip.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[half_span, max(cfg.jaw, JAW_M) / 2 + 0.005, cfg.palm_height / 2],
                  pos=[0, 0, -cfg.finger_length - cfg.palm_height / 2], mass=cfg.mass,
                  rgba=[0.25, 0.25, 0.28, 1], contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY)
    grip.add_site(name="tcp", pos=[0, 0, 0], size=[0.004, 0.004, 0.004], rgba=[1, 0, 0, 1], group=4)
    for side, sign in (("left", -1.0), ("right", 1.0)):
        finger = grip.add_body(name=f"finger_{side}", pos=[0, 0, 0])
        finger.gravcomp = 1.0
        j = finger.add_joint(name=f"finger_{side}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[sign, 0, 0],
                             range=[0, cfg.max_opening / 2], damping=5.0, armature=0.01)
        j.solref_limit = [0.002, 1.0]  # a locked finger is as stiff as the contacts
        finger.add_geom(name=f"finger_{side}", type=mujoco.mjtGeom.mjGEOM_BOX,
                        size=[cfg.finger_thickness / 2, cfg.jaw / 2, cfg.finger_length / 2],
                        pos=[sign * cfg.finger_thickness / 2, 0, -cfg.finger_length / 2], mass=0.05,
                        rgba=[0.7, 0.7, 0.75, 1], contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY)
        # The pad: a slab PAD_SLAB thick about the finger's inner face, where the squeeze's contacts
        # lie. A touch sensor sums the normal forces of the contacts inside it (peak_contact_n); a
        # site and a sensor change nothing in the dynamics.
        finger.add_site(name=f"pad_{side}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0, 0, -cfg.finger_length / 2],
                        size=[PAD_SLAB / 2, cfg.jaw / 2 + 0.001, cfg.finger_length / 2 + 0.001], group=4)
        spec.add_sensor(name=f"pad_{side}_touch", type=mujoco.mjtSensor.mjSENS_TOUCH,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"pad_{side}")
    eq = spec.add_equality(name="finger_coupling", type=mujoco.mjtEq.mjEQ_JOINT)
    eq.name1, eq.name2 = "finger_right", "finger_left"
    eq.data = [0.0, 1.0] + [0.0] * (len(eq.data) - 2)  # q_right = q_left
    eq.solref = [0.002, 1.0]  # stiff: a real gripper's linkage does not give under load
    act = spec.add_actuator(name="fingers", target="finger_left", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_motor()
    act.ctrlrange = [-cfg.actuator_force, cfg.actuator_force]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return grip


@dataclass
class GripperHandles:
    """Indices into a compiled model for the gripper."""

    finger_qpos: tuple[int, int]
    finger_joints: tuple[int, int]
    actuator: int
    finger_geoms: tuple[int, int]
    palm_geom: int
    robot_geoms: np.ndarray
    tcp_site: int
    pad_touch: tuple[int, int]  # sensordata addresses of the pads' touch sensors (left, right)

    @staticmethod
    def from_model(model: mujoco.MjModel) -> GripperHandles:
        def jid(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

        geom = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
        robot = np.flatnonzero(model.geom_contype == ROBOT_CONTYPE)
        joints = (jid("finger_left"), jid("finger_right"))
        return GripperHandles(
            finger_qpos=(int(model.jnt_qposadr[joints[0]]), int(model.jnt_qposadr[joints[1]])),
            finger_joints=joints,
            actuator=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "fingers"),
            finger_geoms=(geom("finger_left"), geom("finger_right")),
            palm_geom=geom("palm"),
            robot_geoms=robot,
            tcp_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp"),
            pad_touch=tuple(int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"pad_{s}_touch")])
                            for s in ("left", "right")),
        )

    def opening(self, data: mujoco.MjData) -> float:
        return float(data.qpos[self.finger_qpos[0]] + data.qpos[self.finger_qpos[1]])


class FingerDrive:
    """The non-back-drivable drive, through the finger joints' limits (see the module doc)."""

    def __init__(self, model: mujoco.MjModel, handles: GripperHandles, cfg: GripperConfig) -> None:
        self.model, self.h, self.cfg = model, handles, cfg
        self._range = model.jnt_range  # a view of the model's array, kept: step() runs every step
        self._fingers = list(zip(handles.finger_joints, handles.finger_qpos))
        self.closing = False
        self.opening = False
        self._close_from = (0.0, 0.0)  # (time, half opening) when the close began
        self._open_from = (0.0, 0.0)  # (time, half opening) when the release began
        self._data: mujoco.MjData | None = None  # the data step() last read, and its qpos view
        self._qpos: np.ndarray | None = None

    def _set_range(self, lo: float, hi: float) -> None:
        for j in self.h.finger_joints:
            self.model.jnt_range[j] = (lo, hi)

    def lock(self, data: mujoco.MjData, half_opening: float) -> None:
        """Hold each finger at `half_opening` from the centre, rigidly."""
        self.closing = self.opening = False
        self._set_range(max(0.0, half_opening - LOCK_SLACK), half_opening)
        data.ctrl[self.h.actuator] = 0.0

    def close(self, data: mujoco.MjData) -> None:
        """Squeeze from here on; the fingers can only move inwards."""
        self.closing, self.opening = True, False
        self._close_from = (float(data.time), float(self.model.jnt_range[self.h.finger_joints[0]][1]))
        data.ctrl[self.h.actuator] = -self.cfg.actuator_force
        self.step(data)

    def step(self, data: mujoco.MjData) -> None:
        """After every physics step: closing, move the inner limit in at the closing speed and
        the outer limit in behind the finger; opening, move the outer limit out at that speed."""
        if self.opening:
            t0, half0 = self._open_from
            outer = min(self.cfg.max_opening / 2, half0 + self.cfg.close_speed * (float(data.time) - t0))
            for j, _ in self._fingers:
                self._range[j, 0], self._range[j, 1] = 0.0, outer
            self.opening = outer < self.cfg.max_opening / 2
            return
        if not self.closing:
            return
        t0, half0 = self._close_from
        inner = max(0.0, half0 - self.cfg.close_speed * (float(data.time) - t0))
        if data is not self._data:  # data.qpos builds a new view at every read: keep the one of this data
            self._data, self._qpos = data, data.qpos
        rng, qpos = self._range, self._qpos
        for j, adr in self._fingers:  # .item(): the element as a Python float, without a numpy scalar
            outer = min(rng.item(j, 1), max(qpos.item(adr), 0.0) + RATCHET_BACKLASH)
            rng[j, 0] = min(inner, outer - LOCK_SLACK)
            rng[j, 1] = outer

    def release(self, data: mujoco.MjData) -> None:
        """Open to the stroke at the closing speed (the only command that moves the fingers outwards)."""
        self.closing, self.opening = False, True
        self._open_from = (float(data.time), max(float(data.qpos[adr]) for _, adr in self._fingers))
        data.ctrl[self.h.actuator] = self.cfg.actuator_force
        self.step(data)

    def open_fully(self, data: mujoco.MjData) -> None:
        """Free the fingers up to the stroke at once (a trial's reset, before anything touches)."""
        self.closing = self.opening = False
        self._set_range(0.0, self.cfg.max_opening / 2)
        data.ctrl[self.h.actuator] = self.cfg.actuator_force
