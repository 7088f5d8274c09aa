"""One closed-loop grasp trial, scored like Jacquard's SGT.

Protocol (TrialConfig holds every number):
 1. The robot is parked out of the camera's view; the observation is rendered.
 2. The policy's grasps are tried in order: the first one the robot can reach (pre-grasp
    and grasp pose have IK solutions) is executed. None reachable: `unreachable`.
 3. Pre-grasp: the fingers are set, rigidly, to the grasp opening + `opening_margin`, and
    the gripper moves to `pregrasp_distance` back along the approach axis (the camera's).
 4. Guarded approach along that axis to the grasp pose: contacts on the robot adding up to
    `approach_force_limit` stop it (a protective stop). A stop, a gripper that ends more
    than `stall_error` short, or an object moved by more than `collision_shift` /
    `collision_turn_deg` compared with the same scene simulated without the robot: `collision`.
 5. Close: the squeeze of a real gripper's datasheet, non-back-drivable (bench.sim.robot.gripper).
    Fingers (nearly) shut or not both touching the object: `empty`.
 6. Lift by `lift_height`. At every step both fingers must touch the object and, once it has
    left the table, it must touch nothing else; it must rise `min_lift`: else `slipped`.
 7. Move, at that height, until the object's centre is above the drop point: the one of
    `drop_points` farther from where the object lay (at least 30 cm of carrying). Held as in
    6 at every step, else `dropped`.
 8. Lower until the object's lowest point is `release_clearance` above the table, open,
    retreat 8 cm up; the object must lie on the table within `drop_radius` of the drop
    point: success, else `missed_drop`.
Options: `nudge` pushes or turns the object (seeded) right after the observation, so that
the plan is stale; `replan_hz` > 0 closes the loop: during steps 3 and 4 the policy is asked
again from a wrist camera and the target follows its grasp (GG-CNN's setting).
Any MuJoCo warning, non-finite state or a contact deeper than `max_penetration`: `sim_error`.
A policy that raises: `policy_error`; one that returns nothing: `no_grasp`. Every result
records when and why holding stopped (`lost_at`), the carry distance and the deepest contact.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from bench.camera import metres_to_px, table_depth
from bench.grasp import Grasp, Rectangle, WorldGrasp, WorldGraspConfig, as_rectangle, to_world
from bench.objects.asset import SimObject
from bench.sim.model_cache import compile_cached
from bench.sim.observation import Observation, observe, observe_from, place_object
from bench.policy import Plan
from bench.provenance import object_hash
from bench.sim.robot.base import Robot
from bench.sim.robot.gripper import FingerDrive, GripperConfig, GripperHandles
from bench.sim.robot import make_robot
from bench.sim.scene import (Scene, SceneConfig, add_object, apply_contact_settings, base_spec, build_scene_model,
                         object_geom_ids, object_qpos_adr, warnings_raised)

# "crashed": the worker running the trial died or hung twice (bench.execution); the trial
# counts as failed, as a crash of the policy's process or the simulator is not a success.
FAILURE_REASONS = ("no_grasp", "unreachable", "collision", "empty", "slipped", "dropped", "missed_drop",
                   "sim_error", "policy_error", "crashed")

# Where held objects are put down: the one farther from where the object lay is used, so
# every trial carries the object at least 30 cm (the object settles within the camera's view,
# |x| < 0.24 m); both are inside the UR5's reach from its base at (0, -0.62).
DROP_POINTS: tuple[tuple[float, float], ...] = ((0.30, 0.0), (-0.30, 0.0))


def choose_drop_point(object_xy: np.ndarray, drop_points: tuple[tuple[float, float], ...]) -> np.ndarray:
    """The drop point farther from where the object lay."""
    return np.array(max(drop_points, key=lambda p: float(np.hypot(p[0] - object_xy[0], p[1] - object_xy[1]))), float)


@dataclass(frozen=True)
class TrialConfig:
    robot: str = "ur5"
    pregrasp_distance: float = 0.10
    lift_height: float = 0.20
    drop_points: tuple[tuple[float, float], ...] = DROP_POINTS
    release_clearance: float = 0.02  # the held object is lowered to this height above the table, then let go
    drop_radius: float = 0.12
    collision_shift: float = 0.02  # m the robot may move the object before closing (vs. the same scene without it)
    collision_turn_deg: float = 20.0
    stall_error: float = 0.003  # m between the commanded and reached grasp pose
    # Guarded approach (a protective stop): the approach stops as soon as the contacts on the
    # robot add up to this force, and the trial is a collision. A protocol setting, not a
    # robot constant; the UR5 (CB3) estimates its TCP force to within 25 N (its manual's
    # table of safety-function tolerances), so a stop threshold must be well above that.
    approach_force_limit: float = 50.0  # N
    max_penetration: float = 0.002  # m; deeper contact anywhere in a trial is sim_error
    # m: before closing, a robot geom inside the object by more than this is a collision. A
    # rigid finger cannot enter a rigid object; soft contacts between light bodies push back
    # with only a few newtons, so an interference must be caught by its depth, not its force.
    approach_interference: float = 0.001
    contact_grace_steps: int = 2  # a finger contact may be missing for this many steps (re-detection)
    clear_height: float = 0.005  # m risen: from here on the lifted object may not touch the table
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
    # Closed loop (GG-CNN's setting): during the pre-grasp move and the approach the policy is
    # asked again, every 1/replan_hz s of simulated time, from a wrist camera (the observation
    # camera's intrinsics, `wrist_camera_offset` behind the fingertips, looking along the
    # approach, with the robot not drawn), and the target follows its best reachable grasp.
    # During the approach only a grasp within `replan_track` of the current one is taken
    # (the same grasp, moved), and re-planning stops `replan_until` before the grasp pose.
    # 0: open loop, the plan from the fixed camera is executed as it is.
    replan_hz: float = 0.0
    replan_until: float = 0.03  # m
    replan_track: float = 0.03  # m
    wrist_camera_offset: float = 0.40  # m: far enough that the view's scale stays near the fixed camera's
    # A seeded disturbance after the first observation, so that an open-loop plan goes stale:
    # "push" slides the object `nudge_push` m in a random horizontal direction, "turn" turns
    # it about the vertical through its centre of mass by a random +-`nudge_turn_deg`.
    nudge: str = "none"  # none | push | turn
    nudge_push: float = 0.03
    nudge_turn_deg: float = 30.0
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
    carry_m: float = 0.0  # horizontal distance from where the object lay to the drop point
    max_penetration_m: float = 0.0  # deepest contact seen during the trial
    lost_at: dict | None = None  # when and why holding stopped: {"phase", "t_s", "why"}
    nudge: dict | None = None  # the disturbance applied after the observation
    replans: int = 0  # closed loop: how many re-plans changed the target

    def to_dict(self) -> dict:
        return asdict(self)


NUDGES = ("none", "push", "turn")


@dataclass
class _Goal:
    """The grasp being executed; the closed loop replaces it as the policy re-plans."""

    wg: WorldGrasp
    R: np.ndarray
    pre: np.ndarray
    q_pre: np.ndarray


class _Failure(Exception):
    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(reason)
        self.reason, self.detail = reason, detail


_array_min = np.minimum.reduce  # ndarray.min without its Python wrapper (a call every step)


def smoothstep(s: float) -> float:
    return s * s * (3 - 2 * s)


class TrialEnv:
    """One object with one robot and gripper; the compiled model is reused across poses."""

    def __init__(self, obj: SimObject, scene_cfg: SceneConfig, trial_cfg: TrialConfig,
                 alone_model: mujoco.MjModel | None = None) -> None:
        """`alone_model`: build_scene_model(obj, scene_cfg)'s model, when the caller has it
        (one compile less per object)."""
        self.obj, self.scene_cfg, self.cfg = obj, scene_cfg, trial_cfg
        spec = base_spec(scene_cfg)
        add_object(spec, obj, scene_cfg.physics)
        self.robot: Robot = make_robot(trial_cfg.robot)
        self.robot.build(spec, trial_cfg.gripper)
        apply_contact_settings(spec, scene_cfg.physics)
        self.spec = spec
        self.model = compile_cached(spec, ["trial", object_hash(obj), obj.spec.id, asdict(scene_cfg),
                                           asdict(trial_cfg)])
        self.data = mujoco.MjData(self.model)
        self.robot.bind(self.model)
        self.grip = GripperHandles.from_model(self.model)
        self.drive = FingerDrive(self.model, self.grip, trial_cfg.gripper)
        self.obj_geoms = set(int(g) for g in object_geom_ids(self.model))
        self.table_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "table")
        ng = self.model.ngeom
        is_obj = np.zeros(ng, bool)
        is_obj[list(self.obj_geoms)] = True
        self._is_robot = np.zeros(ng, bool)
        self._is_robot[self.grip.robot_geoms] = True
        is_arm = self._is_robot.copy()  # robot geoms that are not the gripper's
        is_arm[[*self.grip.finger_geoms, self.grip.palm_geom]] = False
        # What touching each geom means, for contacts(): 1 left finger, 2 right, 4 table, 8 arm.
        bits = np.where(is_arm, 8, 0).astype(np.int64)
        bits[self.grip.finger_geoms[0]] |= 1
        bits[self.grip.finger_geoms[1]] |= 2
        bits[self.table_geom] |= 4
        self._is_obj_list = is_obj.tolist()  # per-step loops index lists (faster than arrays)
        self._is_robot_list = self._is_robot.tolist()
        self._contact_bits_list = bits.tolist()
        self.obj_adr = object_qpos_adr(self.model)
        self.obj_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "object")
        self._hull_points = np.concatenate(obj.hulls)
        # The same scene without the robot: what the object does on its own, so that a
        # collision is judged on what the robot did.
        self._alone_model = alone_model if alone_model is not None else build_scene_model(obj, scene_cfg)[1]
        self._alone = mujoco.MjData(self._alone_model)
        self._alone_body = mujoco.mj_name2id(self._alone_model, mujoco.mjtObj.mjOBJ_BODY, "object")
        self._alone_adr = object_qpos_adr(self._alone_model)
        self.target = np.zeros(0)
        self.scene: Scene | None = None
        self.sim_time = 0.0
        self._phase_name = ""
        self._phase_t0 = 0.0
        self._max_pen = 0.0
        self._on_phase: Callable[[str], None] | None = None
        # Called after every physics step with the env (a video recorder); None: nothing.
        self.on_step: Callable[["TrialEnv"], None] | None = None

    # --- state -------------------------------------------------------------------------
    def reset(self, scene: Scene) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.target = self.robot.home(self.model, self.data)
        self.drive.release(self.data)
        self.data.ctrl[self.grip.actuator] = 0.0
        self.data.qpos[list(self.grip.finger_qpos)] = self.cfg.gripper.max_opening / 2
        place_object(self.model, self.data, scene)
        mujoco.mj_resetData(self._alone_model, self._alone)
        place_object(self._alone_model, self._alone, scene)
        self.scene = scene
        self.sim_time = 0.0
        self._max_pen = 0.0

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
        """(left finger-object, right finger-object, object-table, object-arm) contacts now."""
        n = self.data.ncon
        if n == 0:
            return False, False, False, False
        # A plain loop over the few contacts: every step of the lift and the move runs this,
        # and numpy's per-call cost is several times the loop's here.
        is_obj, bits_of = self._is_obj_list, self._contact_bits_list
        bits = 0
        for a, b in self.data.contact.geom[:n].tolist():
            if is_obj[a] != is_obj[b]:
                bits |= bits_of[b] if is_obj[a] else bits_of[a]
        return bool(bits & 1), bool(bits & 2), bool(bits & 4), bool(bits & 8)

    def robot_contact_force(self) -> tuple[float, int]:
        """Total normal force of the contacts between the robot and the world (object,
        table), and the robot geom that carries most of it."""
        n = self.data.ncon
        if n == 0:
            return 0.0, -1
        g = self.data.contact.geom[:n]
        rob = self._is_robot[g]
        mixed = rob[:, 0] ^ rob[:, 1]
        if not mixed.any():
            return 0.0, -1
        adr = self.data.contact.efc_address[:n][mixed]
        forces = np.where(adr >= 0, self.data.efc_force[np.maximum(adr, 0)], 0.0)  # elliptic: row 0 is normal
        robot_geom = np.where(rob[mixed, 0], g[mixed, 0], g[mixed, 1])
        return float(forces.sum()), int(robot_geom[int(np.argmax(forces))])

    def robot_object_depth(self) -> tuple[float, int]:
        """The deepest robot-object contact now (the first, if several are as deep), and the
        robot geom in it."""
        n = self.data.ncon
        if n == 0:
            return 0.0, -1
        is_obj, is_robot = self._is_obj_list, self._is_robot_list
        deepest, geom, dist = 0.0, -1, None
        for i, (a, b) in enumerate(self.data.contact.geom[:n].tolist()):
            if (is_obj[a] and is_robot[b]) or (is_obj[b] and is_robot[a]):
                if dist is None:
                    dist = self.data.contact.dist[:n].tolist()
                elif dist[i] >= deepest:
                    continue
                deepest, geom = dist[i], (a if is_robot[a] else b)
        return (-float(deepest), int(geom)) if dist is not None else (0.0, -1)

    def _geom_name(self, g: int) -> str:
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"

    def _check_sim(self) -> None:
        warns = warnings_raised(self.data)
        if warns or not np.isfinite(self.data.qpos).all():
            raise _Failure("sim_error", ", ".join(warns) or "non-finite state")

    def _check_penetration(self) -> None:
        n = self.data.ncon
        if n == 0:
            return
        dist = self.data.contact.dist[:n]
        pen = -float(_array_min(dist))
        if pen > self._max_pen:
            self._max_pen = pen
            if pen > self.cfg.max_penetration:
                a, b = self.data.contact.geom[int(dist.argmin())]
                raise _Failure("sim_error", f"penetration {pen * 1000:.1f} mm between {self._geom_name(int(a))} "
                                            f"and {self._geom_name(int(b))} in {self._phase_name}")

    # --- motion ------------------------------------------------------------------------
    def _run(self, targets: list[np.ndarray], duration: float,
             watch: Callable[[float], None] | None = None) -> None:
        """Follow arm targets (already IK-solved waypoints) over `duration`; `watch(t)` runs
        after every step and may end the trial."""
        dt = self.model.opt.timestep
        steps = max(1, int(round(duration / dt)))
        path = np.array([self.target.copy()] + list(targets))
        # Every step's target at once (the same float operations as step by step):
        # smoothstep along the waypoints, the last 15% holding the goal.
        s = np.minimum(1.0, np.arange(1, steps + 1) / (0.85 * steps))
        s = s * s * (3 - 2 * s)
        x = s * (len(path) - 1)
        i = np.minimum(x.astype(np.int64), len(path) - 2)
        goals = path[i] + (x - i)[:, None] * (path[i + 1] - path[i])
        model, data, drive = self.model, self.data, self.drive
        apply, check, step = self.robot.apply, self._check_penetration, mujoco.mj_step
        for goal in goals:
            apply(data, goal)
            step(model, data)
            if drive.closing:
                drive.step(data)
            self.sim_time += dt
            check()
            if self.on_step is not None:
                self.on_step(self)
            if watch is not None:
                watch(self.sim_time - self._phase_t0)
        self.target = path[-1].copy()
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

    def _alone_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's pose in the robot-free copy of the scene after the same time."""
        steps = int(round((self.sim_time - self._alone.time) / self._alone_model.opt.timestep))
        if steps > 0:
            mujoco.mj_step(self._alone_model, self._alone, nstep=steps)
        adr = self._alone_adr
        return self._alone.xipos[self._alone_body].copy(), self._alone.qpos[adr + 3:adr + 7].copy()

    # --- the trial ---------------------------------------------------------------------
    def wrist_camera_pose(self) -> np.ndarray:
        """World-from-camera (OpenCV axes) of the wrist camera: `wrist_camera_offset` behind
        the fingertips along the approach, image x along the opening axis."""
        p, R = self.tcp()
        T = np.eye(4)
        T[:3, :3] = R  # gripper frame: x opening axis, z approach (= camera forward)
        T[:3, 3] = p - R[:, 2] * self.cfg.wrist_camera_offset
        return T

    def observe_wrist(self) -> Observation:
        return observe_from(self.model, self.data, self.scene_cfg, self.wrist_camera_pose(), self.grip.robot_geoms,
                            meta={"object_id": self.obj.spec.id, "camera": "wrist"})

    def _apply_nudge(self) -> dict | None:
        """The seeded push or turn of TrialConfig.nudge, applied to the scene and to its
        robot-free copy alike (so a collision is still judged on what the robot did)."""
        kind = self.cfg.nudge
        if kind == "none":
            return None
        if kind not in NUDGES:
            raise ValueError(f"unknown nudge {kind!r} ({', '.join(NUDGES)})")
        rng = np.random.default_rng([self.scene.seed if self.scene else 0, 0x6E75])
        shift, angle = np.zeros(3), 0.0
        if kind == "push":
            a = rng.uniform(0, 2 * np.pi)
            shift[:2] = self.cfg.nudge_push * np.array([np.cos(a), np.sin(a)])
        else:
            angle = float(np.radians(rng.uniform(-self.cfg.nudge_turn_deg, self.cfg.nudge_turn_deg)))
        qz = np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])
        Rz = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
        for model, data, body, adr in ((self.model, self.data, self.obj_body, self.obj_adr),
                                       (self._alone_model, self._alone, self._alone_body, self._alone_adr)):
            com = data.xipos[body].copy()
            pos = data.qpos[adr:adr + 3].copy()
            quat = np.zeros(4)
            mujoco.mju_mulQuat(quat, qz, data.qpos[adr + 3:adr + 7].copy())
            data.qpos[adr:adr + 3] = com + Rz @ (pos - com) + shift
            data.qpos[adr + 3:adr + 7] = quat
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
        return {"kind": kind, "shift_m": [round(float(v), 4) for v in shift[:2]],
                "turn_deg": round(float(np.degrees(angle)), 2)}

    def _reachable(self, grasps: list[Grasp], obs: Observation, start: np.ndarray) -> tuple[int, Grasp, _Goal] | None:
        """The first grasp whose pre-grasp and grasp poses have IK solutions."""
        cfg = self.cfg
        jaw_px = metres_to_px(cfg.gripper.jaw, obs.K, table_depth(obs.depth))
        for index, grasp in enumerate(grasps):
            wg = to_world(grasp, obs.depth, obs.K, obs.cam_pose, jaw_px=jaw_px, cfg=cfg.world)
            R = wg.rotation()
            pre = wg.position - wg.approach * cfg.pregrasp_distance
            q_pre = self.robot.solve(self.model, pre, R, start)
            q_grasp = self.robot.solve(self.model, wg.position, R, q_pre) if q_pre is not None else None
            if q_grasp is not None:
                return index, grasp, _Goal(wg, R, pre, q_pre)
        return None

    def execute(self, grasps: list[Grasp], obs: Observation, on_phase: Callable[[str], None] | None = None,
                replan: Callable[[Observation], Plan] | None = None) -> TrialResult:
        """Run the first reachable grasp; `on_phase(name)` is called after each phase;
        `replan(wrist_observation)` asks the policy again (bench.policy.call_policy) when
        TrialConfig.replan_hz > 0."""
        timings: dict[str, float] = {}
        if not grasps:
            return TrialResult(False, "no_grasp", timings=timings)
        cfg = self.cfg
        jaw_px = metres_to_px(cfg.gripper.jaw, obs.K, table_depth(obs.depth))
        t0 = time.perf_counter()
        chosen = self._reachable(grasps, obs, self.target)
        timings["ik"] = round(time.perf_counter() - t0, 5)
        if chosen is None:
            return TrialResult(False, "unreachable", timings=timings, detail="no grasp had IK solutions")
        index, grasp, goal = chosen
        wg = goal.wg
        rect = as_rectangle(grasp, jaw_px)
        result = TrialResult(False, None, executed_index=index, world_grasp=wg.to_dict(),
                             image_grasp={"x": rect.x, "y": rect.y, "theta_deg": rect.theta_deg,
                                          "opening": rect.opening, "jaw": rect.jaw, "score": rect.score,
                                          # what the policy returned, so a report draws it as such
                                          "kind": "rectangle" if isinstance(grasp, Rectangle) else "double_dot"},
                             timings=timings)
        self._rise = 0.0
        self._lost: dict | None = None
        self._on_phase = on_phase
        self._replan = replan if cfg.replan_hz > 0 else None
        self._replans = 0
        result.nudge = self._apply_nudge()
        pos0 = self.object_pos()
        drop = choose_drop_point(pos0[:2], cfg.drop_points)
        result.carry_m = round(float(np.hypot(drop[0] - pos0[0], drop[1] - pos0[1])), 4)
        self._goal = goal
        try:
            self._execute(drop)
            result.success = True
        except _Failure as f:
            result.reason, result.detail = f.reason, f.detail
        finally:
            timings.update(self._timings)
        result.world_grasp = self._goal.wg.to_dict()  # the closed loop may have moved it
        result.replans = self._replans
        result.object_rise_m = round(self._rise, 4)
        result.max_penetration_m = round(self._max_pen, 5)
        result.lost_at = self._lost
        return result

    def _phase(self, name: str, fn) -> None:
        t = time.perf_counter()
        self._phase_name, self._phase_t0 = name, self.sim_time
        try:
            fn()
        finally:
            self._timings[name] = round(time.perf_counter() - t, 5)
            if self._on_phase is not None:
                self._on_phase(name)

    def _holding_watch(self, reason: str, allow_table_until_clear: bool, z0: float = 0.0) -> Callable[[float], None]:
        """A per-step check that the object is held: both fingers touch it (a contact may be
        re-detected within `contact_grace_steps`), and, once it has risen `clear_height`
        above where it lay (z0), it touches nothing but the gripper."""
        grace = self.cfg.contact_grace_steps
        missing = {"left": 0, "right": 0}
        state = {"clear": not allow_table_until_clear}

        def lose(t: float, why: str) -> None:
            self._lost = {"phase": self._phase_name, "t_s": round(t, 3), "why": why}
            raise _Failure(reason, f"{why} {t:.2f} s into the {self._phase_name}")

        def watch(t: float) -> None:
            left, right, table, arm = self.contacts()
            for side, touching in (("left", left), ("right", right)):
                missing[side] = 0 if touching else missing[side] + 1
                if missing[side] > grace:
                    lose(t, f"the {side} finger lost the object")
            if arm:
                lose(t, "the object rests on the arm")
            if table and state["clear"]:
                lose(t, "the object touched the table again")
            if not state["clear"] and not table and self.data.xipos[self.obj_body][2] - z0 > self.cfg.clear_height:
                state["clear"] = True
        return watch

    def _replan_step(self, tracking: bool) -> None:
        """Closed loop: render the wrist camera, ask the policy, and take its first reachable
        grasp as the new goal (while tracking, only one within replan_track of the current
        goal). A policy that fails here leaves the goal as it was."""
        wrist = self.observe_wrist()
        plan = self._replan(wrist)
        if plan.error:  # the policy raised: the last plan stands
            return
        grasps = plan.grasps
        if tracking:
            jaw_px = metres_to_px(self.cfg.gripper.jaw, wrist.K, table_depth(wrist.depth))
            grasps = [gr for gr in grasps if np.linalg.norm(
                to_world(gr, wrist.depth, wrist.K, wrist.cam_pose, jaw_px=jaw_px, cfg=self.cfg.world).position
                - self._goal.wg.position) <= self.cfg.replan_track]
        found = self._reachable(grasps, wrist, self.target)
        if found is not None:
            self._goal = found[2]
            self._replans += 1
            g = self.cfg.gripper
            self.drive.lock(self.data, min(g.max_opening, self._goal.wg.opening + g.opening_margin) / 2)

    def _execute(self, drop: np.ndarray) -> None:
        cfg, g = self.cfg, self.cfg.gripper
        self._timings: dict[str, float] = {}
        pos0, quat0 = self.object_pos(), self.object_quat()
        open_to = min(g.max_opening, self._goal.wg.opening + g.opening_margin) / 2
        period = 1.0 / cfg.replan_hz if cfg.replan_hz > 0 else 0.0

        def pregrasp() -> None:
            self.drive.lock(self.data, open_to)
            q_pre = self._goal.q_pre
            if cfg.start_at_pregrasp:
                self.robot.teleport(self.data, q_pre)
                self.target = q_pre.copy()
                self.data.qpos[list(self.grip.finger_qpos)] = open_to
                mujoco.mj_forward(self.model, self.data)
                self._run([q_pre], 0.05)
            elif self._replan is None:
                self._run([q_pre], cfg.t_pregrasp)
            else:  # the same move in slices of one re-planning period, heading for the latest goal
                left = cfg.t_pregrasp
                while left > 1e-9:
                    dt = min(period, left)
                    self._run([self.target + (self._goal.q_pre - self.target) * (dt / left)], dt)
                    left -= dt
                    if left > 1e-9:
                        self._replan_step(tracking=False)

        def guard(t: float) -> None:
            depth, geom = self.robot_object_depth()
            if depth > cfg.approach_interference:
                raise _Failure("collision", f"the {self._geom_name(geom)} ran into the object ({depth * 1000:.1f} mm deep) "
                                            f"{t:.2f} s into the approach")
            force, geom = self.robot_contact_force()
            if force > cfg.approach_force_limit:
                raise _Failure("collision", f"protective stop: {force:.0f} N on the {self._geom_name(geom)} "
                                            f"{t:.2f} s into the approach")

        def approach() -> None:
            if self._replan is None:
                self._run(self._plan_line(self._goal.pre, self._goal.wg.position, self._goal.R), cfg.t_approach,
                          watch=guard)
            else:  # slices at the open-loop speed, re-planning until replan_until short of the grasp
                speed = cfg.pregrasp_distance / cfg.t_approach
                while True:
                    p = self.tcp()[0]
                    gap = float(np.linalg.norm(self._goal.wg.position - p))
                    if gap <= cfg.replan_until + 1e-6:
                        break
                    step = min(gap - cfg.replan_until, speed * period)
                    end = p + (self._goal.wg.position - p) * (step / gap)
                    self._run(self._plan_line(p, end, self._goal.R), step / speed, watch=guard)
                    self._replan_step(tracking=True)
                p = self.tcp()[0]
                gap = float(np.linalg.norm(self._goal.wg.position - p))
                self._run(self._plan_line(p, self._goal.wg.position, self._goal.R), max(gap / speed, 0.05), watch=guard)
            wg = self._goal.wg
            alone_pos, alone_quat = self._alone_pose()
            shift = np.linalg.norm(self.object_pos() - alone_pos)
            turn = np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(self.object_quat(), alone_quat))))))
            if shift > cfg.collision_shift or turn > cfg.collision_turn_deg:
                raise _Failure("collision", f"the robot pushed the object {shift * 100:.1f} cm / {turn:.0f} deg before closing")
            reached = np.linalg.norm(self.tcp()[0] - wg.position)
            if reached > cfg.stall_error:
                raise _Failure("collision", f"gripper stalled {reached * 1000:.0f} mm short of the grasp pose")

        def close() -> None:
            self.drive.close(self.data)
            self._run([self.target], cfg.t_close)
            left, right, _, _ = self.contacts()
            if self.grip.opening(self.data) < 0.002 or not (left and right):
                raise _Failure("empty", f"opening {self.grip.opening(self.data) * 100:.1f} cm, contacts L={left} R={right}")

        def lift() -> None:
            wg, R = self._goal.wg, self._goal.R
            top = wg.position + np.array([0, 0, cfg.lift_height])
            self._run(self._plan_line(wg.position, top, R), cfg.t_lift,
                      watch=self._holding_watch("slipped", allow_table_until_clear=True, z0=float(pos0[2])))
            self._lift_top = top
            _, _, table, _ = self.contacts()
            self._rise = float(self.object_pos()[2] - pos0[2])
            if self._rise < cfg.min_lift or table:
                raise _Failure("slipped", f"object rose {self._rise * 100:.1f} cm, on table={table}")

        def move() -> None:
            # Carry the object's centre (not the gripper's) over the drop point, as a
            # pick-and-place puts the object at its place.
            offset = self.tcp()[0][:2] - self.object_pos()[:2]
            self._above_drop = np.array([drop[0] + offset[0], drop[1] + offset[1], self._lift_top[2]])
            self._run(self._plan_line(self._lift_top, self._above_drop, self._goal.R), cfg.t_move,
                      watch=self._holding_watch("dropped", allow_table_until_clear=False))

        def release() -> None:
            lower = max(0.0, self.object_lowest_z() - cfg.release_clearance)
            low = self._above_drop - np.array([0, 0, lower])
            R = self._goal.R
            if lower > 0.005:
                self._run(self._plan_line(self._above_drop, low, R), cfg.t_lower)
            self.drive.release(self.data)
            self._run([self.target], cfg.t_release)
            # Retreat straight up, so an object leaning on an open finger is let go too.
            self._run(self._plan_line(low, low + np.array([0, 0, cfg.retreat_height]), R), cfg.t_retreat)
            p = self.object_pos()
            off = float(np.hypot(p[0] - drop[0], p[1] - drop[1]))
            _, _, table, _ = self.contacts()
            if off > cfg.drop_radius or not table or self.object_lowest_z() > 0.01:
                raise _Failure("missed_drop", f"object at {off * 100:.1f} cm from the drop point, on table={table}")

        phases = [("pregrasp", pregrasp), ("approach", approach), ("close", close), ("lift", lift)]
        if not cfg.stop_after_lift:
            phases += [("move", move), ("release", release)]
        for name, fn in phases:
            self._phase(name, fn)
