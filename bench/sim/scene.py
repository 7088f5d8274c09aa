"""Scenes: a table, one object dropped at a random pose and settled, and the top-down camera.

A scene is a pure function of (object, seed, SceneConfig). The MJCF is built with MjSpec.
Contact settings follow the usual fix for objects slipping out of MuJoCo grippers (MuJoCo
docs, "Contact" and "Solver" sections; recurring advice on its issue tracker): elliptic
friction cones, impratio 10 (stiffer tangential constraints) and a few noslip iterations
(a post-solve that removes the residual tangential creep pyramidal cones leave).

Friction: three profiles (`--physics`; PhysicsConfig, PHYSICS_PROFILES and every number, cited
where it is set, in bench.sim.physics).
- `padded` (the default): a real 2F-140 with rubber pads on a table. Finger pads have a
  sliding coefficient PAD_FRICTION and a torsional one (condim 4) of a line contact across
  the pad (PAD_TORSION_ARM), the table TABLE_FRICTION; both take priority over the object's
  geoms (MuJoCo uses the higher-priority geom's friction and condim). Every other pair
  (object-arm, robot-table) keeps `friction`.
- `jacquard-sgt`: Jacquard's simulator. One sliding coefficient for every pair, 0.25: what
  pybullet gives two bodies nobody set a friction for (Bullet's URDF loader defaults a link's
  lateral friction to 0.5, URDFLinkContactInfo, and Bullet multiplies a pair's two,
  btManifoldResult::calculateCombinedFriction; spinning and rolling friction default to 0).
  MuJoCo takes the larger of the two geoms' values, so every geom gets 0.25, condim 3.
- `mujoco-defaults`: `padded`'s friction with MuJoCo's own solver defaults, for the
  sensitivity table.
`--friction F` sets every sliding coefficient of the profile to F (PhysicsConfig.with_friction).

Time step: 1 ms until the fingers close, then `squeeze_timestep` (0.5 ms) for the rest of the
trial. Under the 125 N squeeze a light or thin object between two stiff contacts is a stiff
system; at 1 ms its contacts overshoot the 2 mm penetration bound on some steps (`sim_error`
in 4-10% of trials); halving the step from the close on keeps them within it.

Contacts are stiff (solref timeconst 2 ms = 2 steps of 1 ms, the stiffest MuJoCo recommends at
that step, and a solimp near 1) so that a rigid table and rigid fingers are not penetrated by
more than about a millimetre under the forces of a trial; `bench.sim.trial` flags deeper
penetration.

At rest: an object counts as settled when no hull point moved more than `settle_tolerance`
over `settle_hold` seconds (a displacement test: velocities jitter at the 1e-3 level on a
resting contact). One that is still moving at `settle_time_cap` (12 s: round and tippy
objects rock for several seconds; at 4 s 33 of the 390 YCB scenes never came to rest) is
dropped again from another orientation drawn from the same seed; after `max_drop_attempts`
the scene is `UnsettledScene` and is never observed. The trial judges its outcome with the
same test (bench.sim.trial.phases, release).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from bench.camera import CameraConfig
from bench.errors import BenchError
from bench.provenance import object_hash
from bench.sim.appearance import TABLE_RGBA, add_appearance_assets
from bench.sim.model_cache import compile_cached
from bench.sim.physics import PAD_TORSION_ARM, PhysicsConfig


class UnsettledScene(BenchError):
    """The object never came to rest: the scene is reported and skipped, never observed."""
from bench.objects.asset import SimObject

OBJECT_BODY = "object"
CAMERA = "top"
SIDE_CAMERA = "side"  # for people: `bench trial --frames DIR`
HULL_GROUP = 3
VISUAL_GROUP = 2
# Collision bits: the world (table, object) collides with everything; the robot collides
# with the world but not with itself (contype 2 & conaffinity 0 never match).
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 3
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 0


@dataclass(frozen=True)
class SceneConfig:
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    table_half_size: tuple[float, float] = (0.6, 0.5)  # the drop point (0.3, 0) stays 30 cm from the edge
    table_thickness: float = 0.05
    drop_xy_range: float = 0.03  # object centre dropped uniformly within +-3 cm of the table centre
    drop_clearance: float = 0.01  # lowest point starts this far above the table
    settle_time_cap: float = 12.0  # seconds per drop (module docstring)
    settle_tolerance: float = 0.0005  # m: no hull point moved more than this ...
    settle_hold: float = 0.25  # ... over this many seconds: at rest
    max_drop_attempts: int = 5  # drops (new orientations) before the scene is given up
    # Colours and textures (rendering only; bench.sim.appearance): "plain", each object one flat colour
    # hashed from its id on a beige table; "random", object and table colours and textures drawn from the scene's seed.
    appearance: str = "plain"


def scene_seed(seed: int, object_id: str, pose: int) -> int:
    """A scene seed per (run seed, object, pose), stable across machines and set orderings."""
    digest = hashlib.sha256(f"{seed}|{object_id}|{pose}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


@dataclass
class Scene:
    obj: SimObject
    seed: int
    object_pos: np.ndarray
    object_quat: np.ndarray  # wxyz
    settled: bool  # at rest (always True for a scene make_scene returns)
    settle_time: float
    attempts: int
    config: SceneConfig

    def pose_dict(self) -> dict:
        return {"pos": [float(x) for x in self.object_pos], "quat_wxyz": [float(x) for x in self.object_quat]}


def physics_options(spec: mujoco.MjSpec, cfg: PhysicsConfig) -> None:
    spec.option.timestep = cfg.timestep
    spec.option.cone = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}[cfg.cone]
    spec.option.impratio = cfg.impratio
    spec.option.noslip_iterations = cfg.noslip_iterations
    spec.option.integrator = {
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST, "euler": mujoco.mjtIntegrator.mjINT_EULER,
    }[cfg.integrator]


FINGER_GEOMS = ("finger_left", "finger_right")  # bench.sim.robot.gripper names them


def apply_contact_settings(spec: mujoco.MjSpec, cfg: PhysicsConfig) -> None:
    """Friction and contact stiffness of every colliding geom (table, object hulls, robot): the
    only place contact parameters are set (the profiles: module docstring)."""
    for g in spec.geoms:
        if g.contype == 0 and g.conaffinity == 0:
            continue
        g.friction = [cfg.friction, 0.0, 0.0]
        g.condim = 3
        g.solref = list(cfg.solref)
        g.solimp = list(cfg.solimp)
        if g.name == "table" and cfg.table_rolling is not None:
            # condim 6: sliding, torsional (none) and rolling friction; the table's priority makes
            # its values those of every object-table contact
            g.friction = [cfg.table_friction if cfg.table_friction is not None else cfg.friction, 0.0,
                          cfg.table_rolling]
            g.condim = 6
            g.priority = 1
        elif g.name == "table" and cfg.table_friction is not None:
            g.friction = [cfg.table_friction, 0.0, 0.0]
            g.priority = 1
        elif g.name in FINGER_GEOMS and cfg.pad_friction is not None:
            jaw = 2.0 * float(g.size[1])  # the finger box's half-size across the opening axis
            torsion = cfg.pad_friction * PAD_TORSION_ARM * jaw if cfg.pad_torsion else 0.0
            g.friction = [cfg.pad_friction, torsion, 0.0]
            g.condim = 4 if torsion > 0 else 3
            g.priority = 1


def base_spec(cfg: SceneConfig) -> mujoco.MjSpec:
    """Table, light and camera; the object and robot are added to it."""
    spec = mujoco.MjSpec()
    spec.modelname = "graspbench"
    spec.compiler.degree = False  # joint ranges in radians
    physics_options(spec, cfg.physics)
    cam = cfg.camera
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    spec.visual.global_.offwidth = max(cam.width, 640)
    spec.visual.global_.offheight = max(cam.image_height, 480)
    spec.visual.map.znear = 0.01
    spec.visual.map.zfar = 50.0
    spec.stat.extent = 1.0  # fixed, so depth near/far planes do not depend on what is in the scene
    spec.stat.center = [0.0, 0.0, 0.0]
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]

    wb = spec.worldbody
    hx, hy = cfg.table_half_size
    wb.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, cfg.table_thickness / 2],
                pos=[0, 0, -cfg.table_thickness / 2], rgba=list(TABLE_RGBA),
                contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY)
    wb.add_light(name="sun", pos=[0.3, -0.3, 1.5], dir=[-0.2, 0.2, -1], diffuse=[0.5, 0.5, 0.5], castshadow=False)
    # Camera frame: MuJoCo cameras look along their -z with +y up; identity orientation looks straight down.
    fovy = cam.fovy_deg
    wb.add_camera(name=CAMERA, pos=[0, 0, cam.height], quat=[1, 0, 0, 0], fovy=fovy)
    wb.add_camera(name=SIDE_CAMERA, pos=[1.1, 0.55, 0.75], quat=look_at([1.1, 0.55, 0.75], [0.0, -0.2, 0.1]), fovy=45)
    return spec


def look_at(eye: list[float], target: list[float]) -> list[float]:
    """Quaternion of a MuJoCo camera (looking along its -z, +y up) at `eye` facing `target`."""
    back = np.asarray(eye, float) - np.asarray(target, float)
    z = back / np.linalg.norm(back)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, y, z]).flatten())
    return quat.tolist()


def add_object(spec: mujoco.MjSpec, obj: SimObject, physics: PhysicsConfig, name: str = OBJECT_BODY) -> mujoco.MjsBody:
    """The object as a free body `name` (joint `{name}_free`, geoms `{name}_visual` and `{name}_hull{i}`)."""
    body = spec.worldbody.add_body(name=name, pos=[0, 0, 0.5])
    body.add_freejoint(name=f"{name}_free")
    body.explicitinertial = True
    body.mass = obj.mass.mass
    body.ipos = list(obj.mass.com)
    body.iquat = list(obj.mass.iquat)
    body.inertia = list(obj.mass.inertia)
    vis_name = f"{name}_visual"
    vmesh = spec.add_mesh(name=vis_name)
    vmesh.uservert = np.asarray(obj.mesh.vertices, dtype=np.float32).flatten().tolist()
    vmesh.userface = np.asarray(obj.mesh.faces, dtype=np.int32).flatten().tolist()
    vmesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    body.add_geom(name=vis_name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=vis_name, contype=0,
                  conaffinity=0, group=VISUAL_GROUP, rgba=list(obj.rgba), mass=0)
    for i, hull in enumerate(obj.hulls):
        m = spec.add_mesh(name=f"{name}_hull{i}")
        m.uservert = np.asarray(hull, dtype=np.float32).flatten().tolist()
        m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        body.add_geom(name=f"{name}_hull{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=m.name,
                      group=HULL_GROUP, rgba=[0.2, 0.8, 0.2, 0.5], mass=0,
                      contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY)
    apply_contact_settings(spec, physics)
    return body


def object_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    return np.flatnonzero(model.geom_bodyid == bid)


# MuJoCo's warnings by name and index, listed once (each trial's motions check them, about 17 times a trial).
_WARNINGS = tuple((name, int(getattr(mujoco.mjtWarning, name))) for name in dir(mujoco.mjtWarning)
                  if name.startswith("mjWARN_"))


def warnings_raised(data: mujoco.MjData) -> list[str]:
    counts = data.warning.number
    return [name for name, i in _WARNINGS if counts[i] > 0]


def random_quaternion(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def object_qpos_adr(model: mujoco.MjModel) -> int:
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object_free")
    return int(model.jnt_qposadr[jid])


def object_dof_adr(model: mujoco.MjModel) -> int:
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object_free")
    return int(model.jnt_dofadr[jid])


def _drop_height(obj: SimObject, quat: np.ndarray, clearance: float) -> float:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    z = np.asarray(obj.mesh.vertices) @ R.reshape(3, 3).T
    return float(-z[:, 2].min() + clearance)


REST_LOOKS = 5  # looks at the object per settle_hold window


class RestTest:
    """The displacement test for rest (module docstring), fed one look at a time: at rest once
    no hull point moved more than `tolerance` between any of the last REST_LOOKS + 1 looks.
    Scenes settle with it and trials judge their outcome with it."""

    def __init__(self, hull_points: np.ndarray, tolerance: float) -> None:
        self.hull_points, self.tolerance = hull_points, tolerance
        self.history: list[np.ndarray] = []

    def at_rest(self, data: mujoco.MjData, body: int) -> bool:
        R = data.xmat[body].reshape(3, 3)
        self.history.append(self.hull_points @ R.T + data.xpos[body])
        if len(self.history) <= REST_LOOKS:
            return False
        self.history.pop(0)
        # every earlier look within the tolerance of the last (the max of the distances below it),
        # oldest first: a moving object fails at the first look, without the other differences
        last = self.history[-1]
        return all(float(np.abs(h - last).max()) < self.tolerance for h in self.history[:-1])


def settle(model: mujoco.MjModel, data: mujoco.MjData, cfg: SceneConfig, hull_points: np.ndarray) -> tuple[bool, float]:
    """Step until no hull point moved more than `settle_tolerance` over `settle_hold` seconds
    (or the time cap); the object's velocity is then zeroed."""
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    return settle_bodies(model, data, cfg, [body], [hull_points], [object_dof_adr(model)])


def settle_bodies(model: mujoco.MjModel, data: mujoco.MjData, cfg: SceneConfig, bodies: list[int],
                  hull_points: list[np.ndarray], dof_adrs: list[int]) -> tuple[bool, float]:
    """settle() for several free bodies at once: at rest when every one of them is, by the
    same test; their velocities are then zeroed."""
    dt = model.opt.timestep
    chunk = max(1, int(round(cfg.settle_hold / dt / REST_LOOKS)))
    tests = [RestTest(h, cfg.settle_tolerance) for h in hull_points]
    t, settled = 0.0, False
    while t < cfg.settle_time_cap:
        mujoco.mj_step(model, data, nstep=chunk)
        t += chunk * dt
        if not np.isfinite(data.qpos).all():
            break
        # every test is fed every look, so that each keeps its own window
        if all([rest.at_rest(data, body) for rest, body in zip(tests, bodies)]):
            settled = True
            break
    for dof in dof_adrs:
        data.qvel[dof:dof + 6] = 0.0
    mujoco.mj_forward(model, data)
    return settled, t


def scene_model_inputs(obj: SimObject, cfg: SceneConfig) -> list:
    """What the scene model (table, camera, object) is built from: its model-cache key."""
    return ["scene", object_hash(obj), obj.spec.id, asdict(cfg)]


def scene_spec(obj: SimObject, cfg: SceneConfig) -> mujoco.MjSpec:
    """The table, the camera and the object, looking as cfg.appearance says: what every model is built on."""
    spec = base_spec(cfg)
    add_object(spec, obj, cfg.physics)
    add_appearance_assets(spec, cfg.appearance, object_geom="object_visual", table_geom="table")
    return spec


def scene_model(obj: SimObject, cfg: SceneConfig) -> mujoco.MjModel:
    """The scene model (table, camera, object), read from the model cache when it was compiled
    before: its spec, which holds another copy of the meshes, is then never built."""
    return _compiled(obj, cfg, lambda: scene_spec(obj, cfg))


def build_scene_model(obj: SimObject, cfg: SceneConfig) -> tuple[mujoco.MjSpec, mujoco.MjModel]:
    """The scene's spec and its model (scene_model, when the spec is not needed)."""
    spec = scene_spec(obj, cfg)
    return spec, _compiled(obj, cfg, spec)


def _compiled(obj: SimObject, cfg: SceneConfig, spec: mujoco.MjSpec | Callable[[], mujoco.MjSpec]) -> mujoco.MjModel:
    try:
        return compile_cached(spec, scene_model_inputs(obj, cfg))
    except Exception as exc:
        raise BenchError(f"{obj.spec.source}: MuJoCo cannot compile this object ({exc})".splitlines()[0]) from None


def in_view(pos: np.ndarray, cfg: SceneConfig, margin: float = 0.05) -> bool:
    cam = cfg.camera
    half_view = cam.height * np.tan(np.radians(cam.fovy_deg) / 2)
    return bool(abs(pos[0]) < half_view - margin and abs(pos[1]) < half_view - margin and pos[2] > -0.01)


def make_scene(obj: SimObject, seed: int, cfg: SceneConfig | None = None,
               model: mujoco.MjModel | None = None) -> Scene:
    """Drop `obj` at a random pose drawn from `seed` and let it come to rest; a drop that
    does not come to rest in view is redone from the next orientation the seed gives.
    Raises UnsettledScene when no drop does."""
    cfg = cfg or SceneConfig()
    if model is None:
        model = scene_model(obj, cfg)
    data = mujoco.MjData(model)
    adr = object_qpos_adr(model)
    rng = np.random.default_rng(seed)
    hull_points = np.concatenate(obj.hulls)
    total_t = 0.0
    why = ""
    for attempt in range(1, cfg.max_drop_attempts + 1):
        mujoco.mj_resetData(model, data)
        quat = random_quaternion(rng)
        xy = rng.uniform(-cfg.drop_xy_range, cfg.drop_xy_range, size=2)
        data.qpos[adr:adr + 3] = [xy[0], xy[1], _drop_height(obj, quat, cfg.drop_clearance)]
        data.qpos[adr + 3:adr + 7] = quat
        mujoco.mj_forward(model, data)
        settled, t = settle(model, data, cfg, hull_points)
        total_t += t
        warns = warnings_raised(data)
        if warns or not np.isfinite(data.qpos).all():
            raise BenchError(f"{obj.spec.source}: unstable simulation while settling ({', '.join(warns) or 'NaN'})")
        pos = data.qpos[adr:adr + 3].copy()
        if settled and in_view(pos, cfg):
            quat = data.qpos[adr + 3:adr + 7].copy()
            return Scene(obj=obj, seed=seed, object_pos=pos, object_quat=quat / np.linalg.norm(quat), settled=True,
                         settle_time=total_t, attempts=attempt, config=cfg)
        why = "still moving" if not settled else "came to rest out of the camera's view"
    raise UnsettledScene(f"{obj.spec.id} (scene seed {seed}): no rest in {cfg.max_drop_attempts} drops "
                         f"of {cfg.settle_time_cap:g} s (last: {why})")
