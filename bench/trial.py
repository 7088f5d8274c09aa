"""One closed-loop grasp trial, scored like Jacquard's SGT.

Protocol (TrialConfig holds every number):
 1. The robot is parked out of the camera's view; the observation is rendered.
 2. The policy's grasps are tried in order: the first one the robot can reach (pre-grasp
    and grasp pose have IK solutions) is executed. None reachable: `unreachable`.
 3. Pre-grasp: the gripper opens to the grasp opening + margin and moves to
    `pregrasp_distance` back along the approach axis (the camera's axis).
 4. Approach along that axis to the grasp pose. If the gripper or arm displaced the object
    by more than `collision_shift` (or `collision_turn`), or stalled on it: `collision`.
 5. Close with a force-limited servo until the fingers stop. Fingers (nearly) closed or
    not both touching the object: `empty`.
 6. Lift by `lift_height`. Object no longer held, or not lifted clear of the table: `slipped`.
 7. Move sideways, at the lifted height, above the drop point (30 cm from the table centre).
    Object lost on the way: `dropped`.
 8. Lower until the object's lowest point is `release_clearance` above the table, open,
    retreat 8 cm up; the object must lie on the table within `drop_radius` of the drop
    point: success, else `missed_drop`.
Any MuJoCo warning or non-finite state: `sim_error`. A policy that raises: `policy_error`;
one that returns nothing: `no_grasp`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from bench.grasp import Grasp, WorldGrasp, WorldGraspConfig, as_rectangle, to_world
from bench.objects.asset import SimObject
from bench.observation import Observation, observe, place_object
from bench.robot.base import Robot
from bench.robot.floating import FloatingGripper
from bench.robot.gripper import GripperConfig, GripperHandles
from bench.robot.ur5 import UR5
from bench.scene import Scene, SceneConfig, add_object, base_spec, object_geom_ids, object_qpos_adr, warnings_raised

FAILURE_REASONS = ("no_grasp", "unreachable", "collision", "empty", "slipped", "dropped", "missed_drop",
                   "sim_error", "policy_error")

ROBOTS: dict[str, type] = {"ur5": UR5, "floating": FloatingGripper}


@dataclass(frozen=True)
class TrialConfig:
    robot: str = "ur5"
    pregrasp_distance: float = 0.10
    lift_height: float = 0.20
    drop_point: tuple[float, float] = (0.30, 0.0)  # 30 cm from the table centre
    release_clearance: float = 0.02  # the held object is lowered to this height above the table, then let go
    drop_radius: float = 0.12
    collision_shift: float = 0.02  # m
    collision_turn_deg: float = 20.0
    stall_error: float = 0.015  # m between the commanded and reached grasp pose
    held_distance: float = 0.12  # object centre within this of the TCP counts as held
    min_lift: float = 0.10  # the object must rise this much above where it lay
    t_pregrasp: float = 0.7  # seconds of each phase (simulated)
    t_approach: float = 0.4
    t_close: float = 0.45
    t_lift: float = 0.55
    t_move: float = 0.6
    t_lower: float = 0.35
    t_release: float = 0.5
    retreat_height: float = 0.08
    t_retreat: float = 0.4
    waypoint_spacing: float = 0.02  # m between IK waypoints on straight-line moves
    # Labelling shortcuts (bench dataset): start at the pre-grasp pose instead of moving there
    # through free space, and/or stop after the lift (success = lifted and held).
    start_at_pregrasp: bool = False
    stop_after_lift: bool = False
    world: WorldGraspConfig = field(default_factory=WorldGraspConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)


@dataclass
class TrialResult:
    success: bool
    reason: str | None
    executed_index: int | None = None
    world_grasp: dict | None = None
    image_grasp: dict | None = None
    timings: dict = field(default_factory=dict)
    detail: str = ""
    object_rise_m: float = 0.0  # how high the object was lifted above where it lay

    def to_dict(self) -> dict:
        return asdict(self)


class _Failure(Exception):
    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(reason)
        self.reason, self.detail = reason, detail


def smoothstep(s: float) -> float:
    return s * s * (3 - 2 * s)


class TrialEnv:
    """One object with one robot and gripper; the compiled model is reused across poses."""

    def __init__(self, obj: SimObject, scene_cfg: SceneConfig, trial_cfg: TrialConfig) -> None:
        self.obj, self.scene_cfg, self.cfg = obj, scene_cfg, trial_cfg
        spec = base_spec(scene_cfg)
        add_object(spec, obj, scene_cfg.physics)
        self.robot: Robot = ROBOTS[trial_cfg.robot]()
        self.robot.build(spec, trial_cfg.gripper)
        self.spec = spec
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.robot.bind(self.model)
        self.grip = GripperHandles.from_model(self.model)
        self.obj_geoms = set(int(g) for g in object_geom_ids(self.model))
        self._robot_geoms = set(int(g) for g in self.grip.robot_geoms)
        self.table_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "table")
        self.obj_adr = object_qpos_adr(self.model)
        self.obj_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "object")
        self._hull_points = np.concatenate(obj.hulls)
        self.target = np.zeros(0)
        self.finger_target = 0.0
        self.scene: Scene | None = None
        self._on_phase: Callable[[str], None] | None = None

    # --- state -------------------------------------------------------------------------
    def reset(self, scene: Scene) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.target = self.robot.home(self.model, self.data)
        self.finger_target = self.cfg.gripper.max_opening / 2
        self.data.qpos[list(self.grip.finger_qpos)] = self.finger_target
        self.data.ctrl[self.grip.actuator] = self.finger_target
        place_object(self.model, self.data, scene)
        self.scene = scene

    def observe(self) -> Observation:
        return observe(self.model, self.data, self.scene_cfg,
                       meta={"object_id": self.obj.spec.id, "seed": self.scene.seed if self.scene else None})

    def object_pos(self) -> np.ndarray:
        return self.data.xipos[self.obj_body].copy()

    def object_quat(self) -> np.ndarray:
        return self.data.qpos[self.obj_adr + 3:self.obj_adr + 7].copy()

    def object_lowest_z(self) -> float:
        R = self.data.xmat[self.obj_body].reshape(3, 3)
        return float((self._hull_points @ R.T)[:, 2].min() + self.data.xpos[self.obj_body][2])

    def tcp(self) -> tuple[np.ndarray, np.ndarray]:
        s = self.grip.tcp_site
        return self.data.site_xpos[s].copy(), self.data.site_xmat[s].reshape(3, 3).copy()

    def contacts(self) -> tuple[bool, bool, bool, bool]:
        """(left finger-object, right finger-object, object-table, robot-other) contacts."""
        left = right = table = robot = False
        fl, fr = self.grip.finger_geoms
        robot_set = self._robot_geoms
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            a, b = int(c.geom1), int(c.geom2)
            pair = {a, b}
            if pair & self.obj_geoms:
                other = (pair - self.obj_geoms) or pair
                o = next(iter(other))
                left |= o == fl
                right |= o == fr
                table |= o == self.table_geom
                robot |= o in robot_set
            elif pair & robot_set:
                robot = True
        return left, right, table, robot

    def _check_sim(self) -> None:
        warns = warnings_raised(self.data)
        if warns or not np.isfinite(self.data.qpos).all():
            raise _Failure("sim_error", ", ".join(warns) or "non-finite state")

    # --- motion ------------------------------------------------------------------------
    def _run(self, targets: list[np.ndarray], finger: float, duration: float) -> None:
        """Follow arm targets (already IK-solved waypoints) and a finger target over `duration`."""
        dt = self.model.opt.timestep
        steps = max(1, int(round(duration / dt)))
        start = self.target.copy()
        path = [start] + targets
        f0 = self.finger_target
        for k in range(1, steps + 1):
            s = smoothstep(min(1.0, k / (0.85 * steps)))  # the last 15% holds the goal
            x = s * (len(path) - 1)
            i = min(int(x), len(path) - 2)
            tgt = path[i] + (x - i) * (path[i + 1] - path[i])
            self.robot.apply(self.data, tgt)
            self.data.ctrl[self.grip.actuator] = f0 + s * (finger - f0)
            mujoco.mj_step(self.model, self.data)
        self.target = path[-1].copy()
        self.finger_target = finger
        self._check_sim()

    def _plan_line(self, start: np.ndarray, end: np.ndarray, R: np.ndarray) -> list[np.ndarray]:
        """IK waypoints along a straight TCP line; raises unreachable."""
        n = max(1, int(np.ceil(np.linalg.norm(end - start) / self.cfg.waypoint_spacing)))
        out, seed = [], self.target
        for k in range(1, n + 1):
            q = self.robot.solve(self.model, start + (end - start) * k / n, R, seed)
            if q is None:
                raise _Failure("unreachable", f"no IK solution near {np.round(start + (end - start) * k / n, 3).tolist()}")
            out.append(q)
            seed = q
        return out

    # --- the trial ---------------------------------------------------------------------
    def execute(self, grasps: list[Grasp], obs: Observation,
                on_phase: Callable[[str], None] | None = None) -> TrialResult:
        """Run the first reachable grasp; `on_phase(name)` is called after each phase."""
        timings: dict[str, float] = {}
        if not grasps:
            return TrialResult(False, "no_grasp", timings=timings)
        cfg = self.cfg
        jaw_px = cfg.gripper.jaw * obs.K[0, 0] / max(float(np.median(obs.depth)), 1e-3)
        t0 = time.perf_counter()
        chosen = None
        for index, grasp in enumerate(grasps):
            wg = to_world(grasp, obs.depth, obs.K, obs.cam_pose, jaw_px=jaw_px, cfg=cfg.world)
            R = wg.rotation()
            pre = wg.position - wg.approach * cfg.pregrasp_distance
            q_pre = self.robot.solve(self.model, pre, R, self.target)
            q_grasp = self.robot.solve(self.model, wg.position, R, q_pre) if q_pre is not None else None
            if q_grasp is not None:
                chosen = (index, grasp, wg, R, pre, q_pre)
                break
        timings["ik"] = round(time.perf_counter() - t0, 5)
        if chosen is None:
            return TrialResult(False, "unreachable", timings=timings, detail="no grasp had IK solutions")
        index, grasp, wg, R, pre, q_pre = chosen
        rect = as_rectangle(grasp, jaw_px)
        result = TrialResult(False, None, executed_index=index, world_grasp=wg.to_dict(),
                             image_grasp={"x": rect.x, "y": rect.y, "theta_deg": rect.theta_deg,
                                          "opening": rect.opening, "jaw": rect.jaw, "score": rect.score},
                             timings=timings)
        self._rise = 0.0
        self._on_phase = on_phase
        try:
            self._execute(wg, R, pre, q_pre, timings)
            result.success = True
        except _Failure as f:
            result.reason, result.detail = f.reason, f.detail
        result.object_rise_m = round(self._rise, 4)
        return result

    def _phase(self, timings: dict, name: str, fn) -> None:
        t = time.perf_counter()
        try:
            fn()
        finally:
            timings[name] = round(time.perf_counter() - t, 5)
            if self._on_phase is not None:
                self._on_phase(name)

    def _execute(self, wg: WorldGrasp, R: np.ndarray, pre: np.ndarray, q_pre: np.ndarray, timings: dict) -> None:
        cfg, g = self.cfg, self.cfg.gripper
        pos0, quat0 = self.object_pos(), self.object_quat()
        open_to = min(g.max_opening, wg.opening + g.opening_margin) / 2

        def pregrasp() -> None:
            if cfg.start_at_pregrasp:
                self.robot.teleport(self.data, q_pre)
                self.target = q_pre.copy()
                self.data.qpos[list(self.grip.finger_qpos)] = open_to
                self.finger_target = open_to
                mujoco.mj_forward(self.model, self.data)
                self._run([q_pre], open_to, 0.05)
            else:
                self._run([q_pre], open_to, cfg.t_pregrasp)

        def approach() -> None:
            self._run(self._plan_line(pre, wg.position, R), open_to, cfg.t_approach)
            shift = np.linalg.norm(self.object_pos() - pos0)
            turn = np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(self.object_quat(), quat0))))))
            if shift > cfg.collision_shift or turn > cfg.collision_turn_deg:
                raise _Failure("collision", f"object pushed {shift * 100:.1f} cm / {turn:.0f} deg before closing")
            reached = np.linalg.norm(self.tcp()[0] - wg.position)
            if reached > cfg.stall_error:
                raise _Failure("collision", f"gripper stalled {reached * 100:.1f} cm short of the grasp pose")

        def close() -> None:
            self._run([self.target], g.close_target, cfg.t_close)
            left, right, _, _ = self.contacts()
            if self.grip.opening(self.data) < 0.002 or not (left and right):
                raise _Failure("empty", f"opening {self.grip.opening(self.data) * 100:.1f} cm, contacts L={left} R={right}")

        def lift() -> None:
            z0 = pos0[2]
            top = wg.position + np.array([0, 0, cfg.lift_height])
            self._run(self._plan_line(wg.position, top, R), g.close_target, cfg.t_lift)
            self._lift_top = top
            left, right, table, _ = self.contacts()
            rise = self.object_pos()[2] - z0
            self._rise = float(rise)
            held = np.linalg.norm(self.object_pos() - self.tcp()[0]) < cfg.held_distance and (left or right)
            if not held or rise < cfg.min_lift or table:
                raise _Failure("slipped", f"object rose {rise * 100:.1f} cm, held={held}, on table={table}")

        def move() -> None:
            dx, dy = cfg.drop_point
            self._above_drop = np.array([dx, dy, self._lift_top[2]])
            self._run(self._plan_line(self._lift_top, self._above_drop, R), g.close_target, cfg.t_move)
            left, right, table, _ = self.contacts()
            held = np.linalg.norm(self.object_pos() - self.tcp()[0]) < cfg.held_distance and (left or right)
            if not held or table:
                raise _Failure("dropped", "object lost while moving to the drop zone")

        def release() -> None:
            drop = max(0.0, self.object_lowest_z() - cfg.release_clearance)
            low = self._above_drop - np.array([0, 0, drop])
            if drop > 0.005:
                self._run(self._plan_line(self._above_drop, low, R), g.close_target, cfg.t_lower)
            self._run([self.target], g.max_opening / 2, cfg.t_release)
            # Retreat straight up, so an object leaning on an open finger is let go too.
            self._run(self._plan_line(low, low + np.array([0, 0, cfg.retreat_height]), R), g.max_opening / 2,
                      cfg.t_retreat)
            p = self.object_pos()
            off = float(np.hypot(p[0] - cfg.drop_point[0], p[1] - cfg.drop_point[1]))
            _, _, table, _ = self.contacts()
            if off > cfg.drop_radius or not table or self.object_lowest_z() > 0.01:
                raise _Failure("missed_drop", f"object at {off * 100:.1f} cm from the drop point, on table={table}")

        phases = [("pregrasp", pregrasp), ("approach", approach), ("close", close), ("lift", lift)]
        if not cfg.stop_after_lift:
            phases += [("move", move), ("release", release)]
        for name, fn in phases:
            self._phase(timings, name, fn)
