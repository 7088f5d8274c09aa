"""Graded verdicts: the planned grasp executed again in its own scene, perturbed or at lower
friction, to say how robust it is and not only whether one execution held.

- `--repeats K` (K >= 2): after the nominal trial (the record's verdict, unchanged), the
  same plan is executed K more times, each with a seeded Perturbation: the gripper pose
  (where the arm really goes), the object's pose (where the object really is: it is moved
  and settles again) and every friction coefficient (a relative change).
  `success_probability` is the fraction of those K that succeed.
- `--friction-grade`: for a nominal success, the lowest coefficient of the grasp contact
  (the finger pads', from the profile's value down to `friction_floor`) at which the same
  execution still succeeds, by bisection (`min_friction`).

Defaults (PerturbConfig) and where they come from:
- gripper: hand-eye calibration error of a camera on a cobot, 0.930 mm and 0.265 deg
  (Wang et al., "Automatic Robot Hand-Eye Calibration Enabled by Learning-Based 3D Vision",
  arXiv:2311.01335, the abstract's "translation deviation" and "rotation deviation"). It is
  where the arm goes relative to where the camera asked; the arm's own repeatability is
  smaller and comes on top of it on a real cell.
- object: the same paper's error of locating an object with that camera and calibration,
  1.697 mm and 0.994 deg (its 3D-reconstruction experiment).
- friction: ASTM D2534 (coefficient of kinetic friction, precision section): two labs'
  results on the same material differ by more than 0.17 only one time in twenty, a
  reproducibility standard deviation of 0.17 / 2.77 = 0.061; relative to the pads' 0.3
  (bench.sim.physics.PAD_FRICTION) that is 0.2.
Each error is drawn as a zero-mean normal whose root-mean-square is the cited figure: a 3D
offset of the gripper (each axis sigma = figure / sqrt(3)) and a yaw about the approach; a
horizontal shift of the object (each axis figure / sqrt(2)) and a turn about the vertical;
friction scaled by 1 + frac * N(0, 1), never below 5% of its value.

A repeat reuses the scene's compiled model and settled state: it costs one trial's physics,
no compile, no settle from the drop and no render. Perturbations are drawn from
(scene seed, repeat index) alone, so a record is a function of its config and scene.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bench.grasp import Grasp
from bench.policy import Observation, Plan
from bench.sim.scene import Scene
from bench.sim.trial.config import TrialResult
from bench.sim.trial.env import TrialEnv
from bench.sim.trial.nudge import move_object

GRIPPER_MM, GRIPPER_DEG = 0.930, 0.265  # arXiv:2311.01335, hand-eye calibration (module docstring)
OBJECT_MM, OBJECT_DEG = 1.697, 0.994  # arXiv:2311.01335, locating an object (module docstring)
FRICTION_FRAC = 0.2  # ASTM D2534 reproducibility 0.17 / 2.77 over the pads' 0.3 (module docstring)
RESETTLE_CAP_S = 2.0  # a shifted object that still moves after this is judged as it lies


@dataclass(frozen=True)
class PerturbConfig:
    """Root-mean-square sizes of the perturbations (`--perturb POS_MM,ROT_DEG,FRICTION_FRAC[,OBJ_MM,OBJ_DEG]`)."""
    gripper_mm: float = GRIPPER_MM
    gripper_deg: float = GRIPPER_DEG
    friction_frac: float = FRICTION_FRAC
    object_mm: float = OBJECT_MM
    object_deg: float = OBJECT_DEG


@dataclass(frozen=True)
class GradedConfig:
    """What `bench run --repeats K --perturb ... --friction-grade` adds to each trial."""
    repeats: int = 1  # 1: the one-shot trial only
    perturb: PerturbConfig = field(default_factory=PerturbConfig)
    friction_grade: bool = False
    friction_floor: float = 0.1  # the lowest coefficient tried
    bisection_steps: int = 4  # after the floor: resolution (default - floor) / 2**steps
    friction_levels: int = 5  # the summary's curve: evenly from the default down to the floor

    @property
    def active(self) -> bool:
        """Whether a trial does anything beyond its one-shot execution."""
        return self.repeats > 1 or self.friction_grade

    def validate(self) -> None:
        if self.repeats < 1:
            raise ValueError(f"--repeats must be 1 or more, got {self.repeats}")
        p = self.perturb
        if min(p.gripper_mm, p.gripper_deg, p.friction_frac, p.object_mm, p.object_deg) < 0:
            raise ValueError(f"--perturb sizes must be >= 0, got {p}")
        if self.friction_floor <= 0 or self.bisection_steps < 0 or self.friction_levels < 2:
            raise ValueError("friction grading needs a floor > 0, bisection steps >= 0 and at least 2 levels")


@dataclass(frozen=True)
class Perturbation:
    gripper_offset_m: tuple[float, float, float]
    gripper_yaw_deg: float
    object_shift_m: tuple[float, float]
    object_yaw_deg: float
    friction_scale: float

    def to_dict(self) -> dict:
        return {"gripper_mm": [round(1000 * v, 3) for v in self.gripper_offset_m],
                "gripper_yaw_deg": round(self.gripper_yaw_deg, 3),
                "object_mm": [round(1000 * v, 3) for v in self.object_shift_m],
                "object_yaw_deg": round(self.object_yaw_deg, 3), "friction_scale": round(self.friction_scale, 4)}


def draw_perturbation(cfg: PerturbConfig, scene_seed: int, repeat: int) -> Perturbation:
    """The seeded perturbation of repeat `repeat` of the scene `scene_seed` (module docstring)."""
    rng = np.random.default_rng([scene_seed, repeat, 0x67726164])
    g = rng.normal(0.0, cfg.gripper_mm / 1000 / np.sqrt(3), 3)
    g_yaw = rng.normal(0.0, cfg.gripper_deg)
    o = rng.normal(0.0, cfg.object_mm / 1000 / np.sqrt(2), 2)
    o_yaw = rng.normal(0.0, cfg.object_deg)
    scale = max(0.05, 1.0 + cfg.friction_frac * rng.normal())
    return Perturbation(tuple(float(v) for v in g), float(g_yaw), tuple(float(v) for v in o), float(o_yaw),
                        float(scale))


def grasp_friction_default(env: TrialEnv) -> float:
    """The sliding coefficient of the finger-object contact in this env's profile."""
    phys = env.scene_cfg.physics
    return phys.pad_friction if phys.pad_friction is not None else phys.friction


@contextmanager
def friction_changed(env: TrialEnv, scale: float = 1.0, grasp: float | None = None) -> Iterator[None]:
    """Every geom's friction times `scale`, or (`grasp`) the finger pads' sliding coefficient
    set to `grasp` (their torsion in proportion, and priority over the object's geoms so that
    the pair takes it); the compiled model is restored afterwards."""
    model = env.model
    saved_friction, saved_priority = model.geom_friction.copy(), model.geom_priority.copy()
    try:
        if scale != 1.0:
            model.geom_friction[:] = saved_friction * scale
        if grasp is not None:
            for g in env.grip.finger_geoms:
                mu, torsion = saved_friction[g, 0], saved_friction[g, 1]
                model.geom_friction[g, 0] = grasp
                model.geom_friction[g, 1] = torsion * grasp / mu if mu > 0 else 0.0
                model.geom_priority[g] = max(int(model.geom_priority[g]), int(model.geom_priority.max()) + 1)
        yield
    finally:
        model.geom_friction[:] = saved_friction
        model.geom_priority[:] = saved_priority


def execute_again(env: TrialEnv, scene: Scene, grasps: list[Grasp], obs: Observation,
                  perturbation: Perturbation | None = None, grasp_friction: float | None = None,
                  replan: Callable[[Observation], Plan] | None = None) -> TrialResult:
    """The plan `grasps` (made from `obs`) executed once more in `scene`, perturbed and/or with
    the pads' coefficient set to `grasp_friction`."""
    env.reset(scene)
    scale = perturbation.friction_scale if perturbation is not None else 1.0
    with friction_changed(env, scale, grasp_friction):
        if perturbation is not None and (any(perturbation.object_shift_m) or perturbation.object_yaw_deg):
            move_object(env, np.array([*perturbation.object_shift_m, 0.0]), np.radians(perturbation.object_yaw_deg))
            resettle(env)
        offset = None
        if perturbation is not None:
            offset = (np.array(perturbation.gripper_offset_m), np.radians(perturbation.gripper_yaw_deg))
        return env.execute(grasps, obs, replan=replan, offset=offset)


def resettle(env: TrialEnv) -> None:
    """Let a moved object come to rest (the arm parked), then give the robot-free copy the
    same state and start the trial's clock there, as a nominal trial starts from rest."""
    env.wait_until_at_rest(RESETTLE_CAP_S)
    a, adr = env._alone_copy(), env._alone_adr
    env._alone_fresh = False  # no longer the settled scene's copy (bench.sim.alone_cache)
    a.qpos[adr:adr + 7] = env.data.qpos[env.obj_adr:env.obj_adr + 7]
    a.qvel[:] = 0.0
    a.time = 0.0
    mujoco.mj_forward(env._alone_model, a)
    env.sim_time = 0.0


def friction_grade(succeeds: Callable[[float], bool], default: float, floor: float,
                   steps: int) -> tuple[float | None, list[list]]:
    """The lowest coefficient in [floor, default] at which `succeeds(mu)` holds, for a grasp
    that succeeds at `default`: the floor if it holds there, else bisection between a
    failing and a succeeding coefficient for `steps` halvings (assuming that a grasp which
    holds at some friction holds at any higher). Returns it and every (mu, success) tried."""
    if floor >= default:
        return default, []
    tried: list[list] = []
    ok = succeeds(floor)
    tried.append([round(floor, 5), ok])
    if ok:
        return floor, tried
    lo, hi = floor, default
    for _ in range(steps):
        mid = (lo + hi) / 2
        ok = succeeds(mid)
        tried.append([round(mid, 5), ok])
        if ok:
            hi = mid
        else:
            lo = mid
    return round(hi, 5), tried


def grade_trial(env: TrialEnv, scene: Scene, obs: Observation, grasps: list[Grasp], nominal: TrialResult,
                cfg: GradedConfig, replan: Callable[[Observation], Plan] | None = None) -> dict:
    """The graded fields of one trial whose nominal execution gave `nominal`: with repeats,
    each repeat's outcome and success_probability; with friction grading, min_friction (None
    for a failed grasp) and the coefficients tried."""
    out: dict = {}
    executed = nominal.executed_index is not None  # no grasp, or the policy failed: nothing to repeat
    if cfg.repeats > 1:
        outcomes = []
        for k in range(cfg.repeats):
            p = draw_perturbation(cfg.perturb, scene.seed, k)
            if executed:
                r = execute_again(env, scene, grasps, obs, perturbation=p, replan=replan)
                outcomes.append({"success": r.success, "reason": r.reason, "perturbation": p.to_dict()})
            else:
                outcomes.append({"success": False, "reason": nominal.reason, "perturbation": p.to_dict()})
        out["repeats"] = outcomes
        out["success_probability"] = round(sum(o["success"] for o in outcomes) / len(outcomes), 6)
    if cfg.friction_grade:
        default = grasp_friction_default(env)
        out["grasp_friction"] = default
        if nominal.success:
            def succeeds(mu: float) -> bool:
                return execute_again(env, scene, grasps, obs, grasp_friction=mu, replan=replan).success
            out["min_friction"], out["friction_trials"] = friction_grade(succeeds, default, cfg.friction_floor,
                                                                         cfg.bisection_steps)
        else:
            out["min_friction"], out["friction_trials"] = None, []
    return out
