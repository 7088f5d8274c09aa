"""TrialState: one object with one robot and gripper in a compiled model, and what the phases
of a trial ask of it: reset, contacts and forces, motion along IK waypoints, the robot-free
copy of the scene. TrialEnv (bench.sim.trial.env) adds the trial itself."""

from __future__ import annotations

import ctypes
import time
from collections.abc import Callable
from dataclasses import asdict, replace

import mujoco
import numpy as np

from bench.camera import metres_to_px, table_depth, view_geometry
from bench.grasp import Grasp, NoDepth, WorldGrasp, folded, to_world
from bench.objects.asset import SimObject
from bench.policy import Observation
from bench.provenance import object_hash
from bench.sim.alone_cache import cached_alone_pose
from bench.sim.model_cache import compile_cached, model_key
from bench.sim.observation import observe, place_object
from bench.sim.robot import make_robot
from bench.sim.robot.base import Robot
from bench.sim.robot.gripper import LOCK_SLACK, RATCHET_BACKLASH, FingerDrive, GripperHandles
from bench.sim.scene_cache import scene_key
from bench.sim.stereo import StereoHead, stereo_depth
from bench.sim.view_cache import cached_view, view_key
from bench.sim.scene import (
    OBJECT_BODY,
    REST_LOOKS,
    RestTest,
    Scene,
    SceneConfig,
    apply_contact_settings,
    scene_model,
    scene_spec,
    warnings_raised,
)
from bench.sim.trial import compiled
from bench.sim.trial.config import Goal, TrialConfig, TrialFailure

DEEPEST_CONTACT = "deepest_contact"  # the contact sensor of the penetration check


class TrialState:
    """One object with one robot and gripper; the compiled model is reused across poses."""

    # The robot-free copy is the scene model of one object, so its course is cached
    # (bench.sim.alone_cache); a cluttered scene's copy also follows the other objects.
    _alone_cacheable = True

    def __init__(self, obj: SimObject, scene_cfg: SceneConfig, trial_cfg: TrialConfig,
                 alone_model: mujoco.MjModel | Callable[[], mujoco.MjModel] | None = None) -> None:
        """`alone_model`: scene_model(obj, scene_cfg), or a function that gives it,
        when the caller has it (one compile less per object)."""
        self.obj, self.scene_cfg, self.cfg = obj, scene_cfg, trial_cfg
        self.robot: Robot = make_robot(trial_cfg.robot)
        inputs = self._model_inputs()  # the object's hash among them: made once
        self._model_key = model_key(inputs)  # also keys its views (bench.sim.view_cache)
        self.model = compile_cached(self._trial_spec, inputs)  # the spec is built on a miss only
        self.data = mujoco.MjData(self.model)
        self._sensordata = self.data.sensordata  # a view of data's own buffer, fetched once
        self.robot.bind(self.model)
        self.grip = GripperHandles.from_model(self.model)
        deepest = int(self.model.sensor_adr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, DEEPEST_CONTACT)])
        self._contacts_found, self._deepest_dist = deepest, deepest + 1  # sensordata addresses
        self.drive = FingerDrive(self.model, self.grip, trial_cfg.gripper)
        self.table_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "table")
        ng = self.model.ngeom
        self._is_robot = np.zeros(ng, bool)
        self._is_robot[self.grip.robot_geoms] = True
        is_arm = self._is_robot.copy()  # robot geoms that are not the gripper's
        is_arm[[*self.grip.finger_geoms, self.grip.palm_geom]] = False
        # What touching each geom means, for contacts(): 1 left finger, 2 right, 4 table, 8 arm.
        bits = np.where(is_arm, 8, 0).astype(np.int64)
        bits[self.grip.finger_geoms[0]] |= 1
        bits[self.grip.finger_geoms[1]] |= 2
        bits[self.table_geom] |= 4
        self._is_robot_list = self._is_robot.tolist()
        self._contact_bits_list = bits.tolist()
        # The same scene without the robot: what the object does on its own, so that a
        # collision is judged on what the robot did. Loaded when first stepped (_alone_copy): a
        # trial whose robot-free pose is cached (bench.sim.alone_cache) never reads that model.
        self._alone_source = alone_model
        self._alone_model: mujoco.MjModel | None = None
        self._alone: mujoco.MjData | None = None
        self._alone_placed = True  # the copy holds the last reset's scene (nothing to place yet)
        self._alone_fresh = False
        self._scene_model_key: str | None = None  # bench.sim.scene_cache.scene_key, when first needed
        # Each object's body, geoms, free joint and hull points, here and in the robot-free copy.
        self.object_bodies = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, b) for b in self._body_names()]
        self.object_geoms = [np.flatnonzero(self.model.geom_bodyid == b) for b in self.object_bodies]
        self.object_adrs = [int(self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT,
                                                                          f"{b}_free")]) for b in self._body_names()]
        self.object_hulls = [np.concatenate(o.hulls) for o in self._objects()]
        self.focus([0])
        self.target = np.zeros(0)
        self.scene: Scene | None = None
        self.sim_time = 0.0
        self._phase_name = ""
        self._phase_t0 = 0.0
        self._max_pen = 0.0
        self._peak_contact = 0.0  # N: the squeeze's largest pad force so far (peak_contact_n)
        self._on_phase: Callable[[str], None] | None = None
        # Called after every physics step with the env (a video recorder); None: nothing.
        self.on_step: Callable[["TrialState"], None] | None = None
        # The per-step loop in C (bench.sim.trial.compiled) when it can be built; False: the Python loop.
        self.use_compiled = compiled.enabled()
        self._loop: compiled.StepLoop | None = None
        self._loop_arrays: dict[str, np.ndarray] = {}

    def _trial_spec(self) -> mujoco.MjSpec:
        """The world with the robot and the penetration check's sensor: what the model compiles from."""
        spec = self._world_spec()
        self.robot.build(spec, self.cfg.gripper)
        # The deepest of all the scene's contacts, found in C after each step's collision pass
        # (MuJoCo's contact sensor over every contact, its minimum distance): the penetration check
        # reads two numbers a step instead of the contact array. A sensor changes nothing in the dynamics.
        spec.add_sensor(name=DEEPEST_CONTACT, type=mujoco.mjtSensor.mjSENS_CONTACT,
                        intprm=[(1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND))
                                | (1 << int(mujoco.mjtConDataField.mjCONDATA_DIST)), 1, 1])  # found, dist; mindist; 1
        apply_contact_settings(spec, self.scene_cfg.physics)
        return spec

    # --- which objects the trial's checks look at (one, unless the scene holds several) -----
    def _world_spec(self) -> mujoco.MjSpec:
        """The table, camera and object(s) that the robot is added to."""
        return scene_spec(self.obj, self.scene_cfg)

    def _model_inputs(self) -> list:
        return ["trial", object_hash(self.obj), self.obj.spec.id, asdict(self.scene_cfg), asdict(self.cfg)]

    def _build_alone_model(self) -> mujoco.MjModel:
        return scene_model(self.obj, self.scene_cfg)

    def _alone_copy(self) -> mujoco.MjData:
        """The robot-free copy, loaded, holding the last reset's scene (or what moved it since)."""
        if self._alone_model is None:
            source = self._alone_source
            model = source() if callable(source) else source if source is not None else self._build_alone_model()
            self._alone_model, self._alone = model, mujoco.MjData(model)
            self._alone_bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in self._body_names()]
            self._alone_adrs = [int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{b}_free")])
                                for b in self._body_names()]
            self._alone_body, self._alone_adr = self._alone_bodies[self.primary], self._alone_adrs[self.primary]
        if not self._alone_placed:
            mujoco.mj_resetData(self._alone_model, self._alone)
            place_object(self._alone_model, self._alone, self.scene)
            self._alone_placed = True
        return self._alone

    def _body_names(self) -> list[str]:
        return [OBJECT_BODY]

    def _objects(self) -> list[SimObject]:
        return [self.obj]

    def focus(self, objects: list[int], primary: int | None = None) -> None:
        """Judge the trial on these objects (indices into object_bodies): contacts() and the
        penetration of the robot count them as "the object"; the primary one (default: the
        first) is the one whose pose, lift and drop are followed."""
        primary = objects[0] if primary is None else primary
        self.focused = list(objects)
        self.primary = primary
        self.obj_geoms = set(int(g) for i in objects for g in self.object_geoms[i])
        is_obj = np.zeros(self.model.ngeom, bool)
        is_obj[list(self.obj_geoms)] = True
        self._is_obj_list = is_obj.tolist()  # per-step loops index lists (faster than arrays)
        self._is_obj_u8 = is_obj.astype(np.uint8)  # the same, for the compiled loop
        self.obj_adr = self.object_adrs[primary]
        self.obj_body = self.object_bodies[primary]
        self._hull_points = self.object_hulls[primary]
        if self._alone_model is not None:
            self._alone_body = self._alone_bodies[primary]
            self._alone_adr = self._alone_adrs[primary]


    # --- state -------------------------------------------------------------------------
    def reset(self, scene: Scene) -> None:
        self.model.opt.timestep = self.scene_cfg.physics.timestep  # the squeeze's shorter step ends here
        mujoco.mj_resetData(self.model, self.data)
        self.target = self.robot.home(self.model, self.data)
        self.drive.open_fully(self.data)
        self.data.ctrl[self.grip.actuator] = 0.0
        self.data.qpos[list(self.grip.finger_qpos)] = self.cfg.gripper.max_opening / 2
        place_object(self.model, self.data, scene)
        self._alone_placed = False  # placed in the robot-free copy when that is first needed
        self._alone_fresh = True  # the copy holds the scene as settled (moving it clears this)
        self.scene = scene
        self.sim_time = 0.0
        self._max_pen = 0.0
        self._peak_contact = 0.0

    def observe(self, stereo: StereoHead | None = None, cached: bool = False) -> Observation:
        """The fixed camera's view; `stereo` (--depth stereo): its depth as that head measures it
        (bench.sim.stereo), RGB and mask unchanged. `cached`: read from, or kept in, the view
        cache (bench.sim.view_cache), for callers that draw the same state again in later runs."""
        # The parked robot is out of the default camera's view; a wider camera (--camera jacquard)
        # would catch its base at the image's edge, so it is never drawn: the view is the scene's.
        def draw() -> Observation:
            obs = observe(self.model, self.data, self.scene_cfg, hidden_geoms=self.grip.robot_geoms,
                          meta={"object_id": self.obj.spec.id, "seed": self.scene.seed if self.scene else None})
            return self.with_stereo(obs, stereo)

        if not cached:
            return self.with_geometry(draw())
        key = view_key(self._model_key, self.data, self.scene.seed if self.scene else None, stereo)
        return self.with_geometry(cached_view(key, draw))

    def with_stereo(self, obs: Observation, stereo: StereoHead | None) -> Observation:
        """`obs` with its depth as `stereo` measures this scene (None: unchanged)."""
        if stereo is None:
            return obs
        depth = stereo_depth(self.model, self.data, self.scene_cfg, obs.rgb, obs.depth, stereo,
                             hidden_geoms=self.grip.robot_geoms)
        return replace(obs, depth=depth, meta={**obs.meta, "depth": "stereo"})

    def with_geometry(self, obs: Observation) -> Observation:
        """`obs` told what its pixels mean for this gripper (Observation.geometry)."""
        g = self.cfg.gripper
        return replace(obs, geometry=view_geometry(obs.K, obs.depth, g.jaw, g.max_opening))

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
            raise TrialFailure("sim_error", ", ".join(warns) or "non-finite state")

    def _check_penetration(self) -> None:
        """At a new deepest contact (_run calls it only when the contact sensor found one deeper
        than self._max_pen): record it, and fail the trial when it is deeper than allowed."""
        pen = -float(self._sensordata[self._deepest_dist])  # the deepest contact's distance: min(data.contact.dist)
        self._max_pen = pen
        if pen > self.cfg.max_penetration:
            n = self.data.ncon
            a, b = self.data.contact.geom[int(self.data.contact.dist[:n].argmin())]
            raise TrialFailure("sim_error", f"penetration {pen * 1000:.1f} mm between {self._geom_name(int(a))} "
                                        f"and {self._geom_name(int(b))} in {self._phase_name}")

    def begin_squeeze(self) -> None:
        """From the close on, step at PhysicsConfig.squeeze_timestep (bench.sim.scene)."""
        self.model.opt.timestep = self.scene_cfg.physics.squeeze_timestep

    def wait_until_at_rest(self, cap: float) -> bool:
        """Hold the arm still until the object is at rest by the scene's own test (no hull
        point moved more than settle_tolerance over settle_hold), for at most `cap` seconds;
        False if it still moves then."""
        if cap <= 0:
            return True  # judged at once (records made before the wait: LEGACY_FIELDS)
        look = self.scene_cfg.settle_hold / REST_LOOKS
        rest = RestTest(self._hull_points, self.scene_cfg.settle_tolerance)
        waited = 0.0
        while waited < cap - 1e-9:
            self._run([self.target], look)
            waited += look
            if rest.at_rest(self.data, self.obj_body):
                return True
        return False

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
        lib = compiled.library() if self.use_compiled else None
        hook = self._compiled_hook()
        if lib is None or hook is False or not (watch is None or hasattr(watch, "to_loop")):
            self._run_python(goals, dt, watch)
        else:
            self._run_compiled(lib, goals, dt, watch, hook)
        self.target = path[-1].copy()
        self._check_sim()

    def _run_python(self, goals: np.ndarray, dt: float, watch: Callable[[float], None] | None) -> None:
        """The per-step loop in Python: the reference the compiled loop (steploop.c) matches,
        and the loop for hooks and watches it does not know (a video recorder)."""
        model, data, drive = self.model, self.data, self.drive
        # data.ctrl and data.sensordata are views of data's own buffers: fetched once, not per step
        # (each attribute read builds a new numpy view, which cost more than writing the targets).
        ctrl, arm, check, step = data.ctrl, self.robot.actuators, self._check_penetration, mujoco.mj_step
        sensed, found, dist = self._sensordata, self._contacts_found, self._deepest_dist
        (pad_l, pad_r) = self.grip.pad_touch
        peak, max_pen = self._peak_contact, self._max_pen
        for goal in goals:
            ctrl[arm] = goal  # self.robot.apply(data, goal)
            step(model, data)
            if drive.closing or drive.opening:
                drive.step(data)
                if drive.closing:  # the squeeze: the larger pad's total normal force
                    peak = max(peak, sensed[pad_l], sensed[pad_r])
                    self._peak_contact = peak
            self.sim_time += dt
            if sensed[found] and -sensed[dist] > max_pen:  # the check has work only at a new deepest contact
                check()
                max_pen = self._max_pen
            if self.on_step is not None:
                self.on_step(self)
            if watch is not None:
                watch(self.sim_time - self._phase_t0)

    def _compiled_hook(self) -> np.ndarray | None | bool:
        """What on_step does, for the compiled loop: None (nothing), False (a hook only Python
        can run: the Python loop is used), or a per-geom mask (a cluttered trial's first-touch
        watch, TrialState subclasses)."""
        return None if self.on_step is None else False

    def _loop_struct(self) -> "compiled.StepLoop":
        """The compiled loop's fixed fields (one per state; the per-call ones are set by _run_compiled)."""
        if self._loop is None:
            m, g, cfg = self.model, self.grip, self.cfg
            arm = self.robot.actuators
            arm_ids = np.arange(m.nu)[arm] if isinstance(arm, slice) else np.asarray(arm)
            self._loop_arrays = {
                "arm": compiled.int_array(arm_ids),
                "finger_jnt": compiled.int_array([j for j, _ in self.drive._fingers]),
                "finger_qadr": compiled.int_array([a for _, a in self.drive._fingers]),
                "is_robot": np.ascontiguousarray(self._is_robot, dtype=np.uint8),
                "bits_of": compiled.int_array(self._contact_bits_list),
            }
            a = self._loop_arrays
            s = compiled.StepLoop()
            s.n_arm = len(a["arm"])
            s.arm = compiled.pointer(a["arm"], compiled.c_int_p)
            s.close_speed, s.half_max = cfg.gripper.close_speed, cfg.gripper.max_opening / 2
            s.backlash, s.slack = RATCHET_BACKLASH, LOCK_SLACK
            s.n_fingers = len(a["finger_jnt"])
            s.finger_jnt = compiled.pointer(a["finger_jnt"], compiled.c_int_p)
            s.finger_qadr = compiled.pointer(a["finger_qadr"], compiled.c_int_p)
            s.pad_l, s.pad_r = g.pad_touch
            s.found_adr, s.dist_adr = self._contacts_found, self._deepest_dist
            s.max_penetration = cfg.max_penetration
            s.is_robot = compiled.pointer(a["is_robot"], compiled.c_uchar_p)
            s.bits_of = compiled.pointer(a["bits_of"], compiled.c_int_p)
            self._loop = s
        return self._loop

    def _run_compiled(self, lib, goals: np.ndarray, dt: float, watch, hook: np.ndarray | None) -> None:
        """_run_python's steps in C (bench.sim.trial.compiled): a step whose checks might end the
        trial comes back with its physics done, and its checks run here by the same code as in
        _run_python; then the C loop goes on from the next step."""
        s = self._loop_struct()
        goals = np.ascontiguousarray(goals, dtype=np.float64)
        s.goals = compiled.pointer(goals, compiled.c_double_p)
        s.nsteps, s.dt, s.start = len(goals), dt, 0
        s.is_obj = compiled.pointer(self._is_obj_u8, compiled.c_uchar_p)
        drive, model_adr, data_adr = self.drive, self.model._address, self.data._address
        sensed, found, dist = self._sensordata, self._contacts_found, self._deepest_dist
        while True:
            s.touch_target = None if hook is None else compiled.pointer(hook, compiled.c_uchar_p)
            if watch is None:
                s.watch = compiled.WATCH_NONE
            else:
                watch.to_loop(s)
            s.closing, s.opening = drive.closing, drive.opening
            (s.close_t0, s.close_half0), (s.open_t0, s.open_half0) = drive._close_from, drive._open_from
            s.peak, s.max_pen, s.sim_time = self._peak_contact, self._max_pen, self.sim_time
            failed = lib.gb_run_steps(model_adr, data_adr, ctypes.byref(s))
            drive.closing, drive.opening = bool(s.closing), bool(s.opening)
            self._peak_contact, self._max_pen, self.sim_time = s.peak, s.max_pen, s.sim_time
            if watch is not None:
                watch.from_loop(s)
            if failed:
                raise mujoco.FatalError(s.error.decode(errors="replace"))
            if not s.pending:
                return
            # The step's checks, as _run_python runs them after each step.
            if sensed[found] and -sensed[dist] > self._max_pen:
                self._check_penetration()
            if self.on_step is not None:
                self.on_step(self)
            if watch is not None:
                watch(self.sim_time - self._phase_t0)
            s.start = s.done
            hook = self._compiled_hook()  # the hook may have finished its work

    def _plan_line(self, start: np.ndarray, end: np.ndarray, R: np.ndarray) -> list[np.ndarray]:
        """IK waypoints along a straight TCP line; raises unreachable."""
        n = max(1, int(np.ceil(np.linalg.norm(end - start) / self.cfg.waypoint_spacing)))
        out, seed = [], self.target
        for k in range(1, n + 1):
            q = self.robot.solve(self.model, start + (end - start) * k / n, R, seed)
            if q is None:
                raise TrialFailure("unreachable", f"no IK solution near {np.round(start + (end - start) * k / n, 3).tolist()}")
            out.append(q)
            seed = q
        return out

    def _alone_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's pose in the robot-free copy of the scene after the same time (from the
        cache when the copy still holds the settled scene: bench.sim.alone_cache)."""
        if self._alone_cacheable and self._alone_fresh and (not self._alone_placed or self._alone.time == 0.0):
            # the copy still holds the settled scene at time 0 (the scene model's own timestep)
            steps = int(round(self.sim_time / self.scene_cfg.physics.timestep))
            if steps > 0:
                if self._scene_model_key is None:
                    self._scene_model_key = scene_key(self.obj, self.scene_cfg)
                return cached_alone_pose(self._scene_model_key, self.scene, steps, lambda: self._step_alone(steps))
        alone = self._alone_copy()
        return self._step_alone(int(round((self.sim_time - alone.time) / self._alone_model.opt.timestep)))

    def _step_alone(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        self._alone_copy()
        if steps > 0:
            mujoco.mj_step(self._alone_model, self._alone, nstep=steps)
        adr = self._alone_adr
        return self._alone.xipos[self._alone_body].copy(), self._alone.qpos[adr + 3:adr + 7].copy()

    # --- the trial ---------------------------------------------------------------------


    def reachable(self, grasps: list[Grasp], obs: Observation, start: np.ndarray) -> tuple[int, Grasp, Goal] | None:
        """The first grasp whose pre-grasp and grasp poses have IK solutions."""
        cfg = self.cfg
        jaw_px = metres_to_px(cfg.gripper.jaw, obs.K, table_depth(obs.depth))
        for index, grasp in enumerate(grasps):
            grasp = folded(grasp)
            try:
                wg = to_world(grasp, obs.depth, obs.K, obs.cam_pose, jaw_px=jaw_px, cfg=cfg.world)
            except NoDepth:  # over a stereo camera's hole: it cannot be placed, as a grasp without IK
                continue
            goal = self.goal_for(wg, start)
            if goal is not None:
                return index, grasp, goal
        return None

    def goal_for(self, wg: WorldGrasp, start: np.ndarray) -> Goal | None:
        """`wg` with IK solutions for its pre-grasp and grasp poses, solved from `start` (the
        grasp pose from the pre-grasp's solution), or None when either has none."""
        R = wg.rotation()
        pre = wg.position - wg.approach * self.cfg.pregrasp_distance
        q_pre = self.robot.solve(self.model, pre, R, start)
        if q_pre is None or self.robot.solve(self.model, wg.position, R, q_pre) is None:
            return None
        return Goal(wg, R, pre, q_pre)

    def _phase(self, name: str, fn) -> None:
        t = time.perf_counter()
        self._phase_name, self._phase_t0 = name, self.sim_time
        try:
            fn()
        finally:
            self._timings[name] = round(time.perf_counter() - t, 5)
            if self._on_phase is not None:
                self._on_phase(name)
