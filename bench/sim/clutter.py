"""Scenes of several objects: a pile or a packed table (`--scene pile|packed`).

A clutter scene is a pure function of (the objects, the seed, SceneConfig, ClutterConfig): the
objects are drawn from the set by `draw_objects` (seeded), then
- `pile`: dropped together, one above the other at random orientations, over the middle third
  of the workspace, inside four walls as wide as the workspace, and settled; the walls are then
  taken away (the same model without them) and the objects settle again, so that the pile
  slumps as a real heap does once its box is lifted (the procedure the issue cites from VGN:
  objects dropped into a box that is then removed);
- `packed`: placed upright (each mesh in its own frame, z up) at a random yaw and a random spot
  of the workspace, no two footprints (the convex outline seen from above) closer than
  `packed_gap` and every footprint inside the workspace, lowered onto the table and settled.
  Five YCB objects often do not fit a 30 cm square (the plate, the skillet lid, the bowl): a drawn
  object that finds no room among the others is passed over for the next of the set's spares, in
  a seeded order (`packed_choice`; the scene's record lists what was passed over).
Every object must come to rest (the single-object scene's rest test, on each body) inside the
camera's view and on the table; otherwise the scene is dropped again from the next draw of the
seed, and after `max_drop_attempts` it is an UnsettledScene (reported and skipped).

The workspace is a square of `workspace` (30 cm) centred on the table: the default camera sees
58 cm of table (bench.camera), so an object as long as the largest YCB object (24 cm) lying at
the workspace's edge stays in view, and the drop points (+-30 cm) with their 12 cm drop radius
lie outside it. An object whose longest side exceeds the workspace cannot be part of a scene:
that is one error line (`check_fits`).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import mujoco
import numpy as np

from bench.cache import cache_enabled, cache_root, load_entry, write_entry
from bench.errors import BenchError
from bench.objects.asset import SimObject
from bench.provenance import object_hash
from bench.sim.model_cache import compile_cached, model_key
from bench.sim.physics import clutter_physics
from bench.sim.scene import (
    WORLD_CONAFFINITY,
    WORLD_CONTYPE,
    SceneConfig,
    UnsettledScene,
    add_object,
    apply_contact_settings,
    base_spec,
    in_view,
    random_quaternion,
    settle_bodies,
    warnings_raised,
)

SCENE_KINDS = ("single", "pile", "packed")  # --scene; single is the one-object scene of bench.sim.scene


@dataclass(frozen=True)
class ClutterConfig:
    kind: str = "pile"  # pile | packed
    objects_per_scene: int = 5
    workspace: float = 0.30  # m, the side of the square the objects start in (module docstring)
    wall_height: float = 0.40  # m: a pile's walls, above its tallest start
    drop_gap: float = 0.01  # m between one object's lowest point and the one below it, at a pile's start
    packed_gap: float = 0.01  # m between two footprints of a packed scene
    placement_tries: int = 1000  # random spots and yaws tried per object of a packed scene


def clutter_scene_config(cfg: SceneConfig) -> SceneConfig:
    """`cfg` as a clutter scene takes it: its physics with the table's rolling resistance
    (bench.sim.physics.clutter_physics). Every command that builds a pile or packed scene starts
    from this, so that the rolling lever arm is in the config it records."""
    physics = clutter_physics(cfg.physics)
    return cfg if physics == cfg.physics else replace(cfg, physics=physics)


def object_body(i: int) -> str:
    return f"object_{i}"


def draw_objects(ids: list[str], n: int, seed: int, scene: int) -> list[str]:
    """The objects of scene `scene`: `n` distinct ids drawn uniformly from `ids` (sorted first,
    so the draw does not depend on the set's listing order) by a generator seeded from
    sha256(seed|scene); the draw's order is the scene's object order."""
    pool = sorted(ids)
    if not 0 < n <= len(pool):
        raise BenchError(f"--objects-per-scene {n}: the set has {len(pool)} objects (give 1 to {len(pool)})")
    digest = hashlib.sha256(f"{seed}|clutter|{scene}".encode()).digest()
    rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
    return [pool[i] for i in rng.choice(len(pool), size=n, replace=False)]


def draw_spares(ids: list[str], drawn: list[str], seed: int, scene: int) -> list[str]:
    """The set's other ids in a seeded order (sha256(seed|spares|scene)): what a packed scene takes,
    in turn, in place of a drawn object that finds no room (packed_choice)."""
    rest = [i for i in sorted(ids) if i not in set(drawn)]
    digest = hashlib.sha256(f"{seed}|spares|{scene}".encode()).digest()
    rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
    return [rest[i] for i in rng.permutation(len(rest))]


def packed_choice(candidates: list[SimObject], n: int, clutter: ClutterConfig, seed: int) -> tuple[list[int], list[int]]:
    """Which `n` of `candidates` (the drawn objects, then the spares, in order) a packed scene holds:
    each in turn is placed among those already taken (the largest first is not possible here: the
    order is the draw's), and one that finds no room in `placement_tries` is passed over. Returns
    (taken, passed over) as indices into `candidates`; fewer than `n` taken when the spares run out."""
    rng = np.random.default_rng(seed)
    half_ws = clutter.workspace / 2
    placed: list[np.ndarray] = []
    taken, passed = [], []
    for k, obj in enumerate(candidates):
        if len(taken) == n:
            break
        outline0 = _footprint(obj)
        for _ in range(clutter.placement_tries):
            yaw = float(rng.uniform(-np.pi, np.pi))
            xy = rng.uniform(-half_ws, half_ws, size=2)
            outline = _turned(outline0, xy, yaw)
            if np.abs(outline).max() <= half_ws and not any(_overlap(outline, c, clutter.packed_gap) for c in placed):
                placed.append(outline)
                taken.append(k)
                break
        else:
            passed.append(k)
    return taken, passed


def clutter_seed(seed: int, scene: int) -> int:
    """The settling seed of scene `scene` of a run seeded `seed`."""
    digest = hashlib.sha256(f"{seed}|clutter-scene|{scene}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


def check_fits(objs: list[SimObject], clutter: ClutterConfig) -> None:
    """One error line for an object too large for the workspace."""
    for obj in objs:
        longest = float(np.max(obj.extents))
        if longest > clutter.workspace:
            raise BenchError(f"{obj.spec.id}: {longest * 100:.1f} cm long, longer than the {clutter.workspace * 100:g} cm "
                             "clutter workspace")


def _walls(spec: mujoco.MjSpec, clutter: ClutterConfig) -> None:
    half, t, h = clutter.workspace / 2, 0.01, clutter.wall_height
    for k, (x, y, sx, sy) in enumerate(((half + t, 0, t, half + 2 * t), (-half - t, 0, t, half + 2 * t),
                                        (0, half + t, half + 2 * t, t), (0, -half - t, half + 2 * t, t))):
        spec.worldbody.add_geom(name=f"pile_wall{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[sx, sy, h / 2],
                                pos=[x, y, h / 2], rgba=[1, 1, 1, 0.2], contype=WORLD_CONTYPE,
                                conaffinity=WORLD_CONAFFINITY)


def clutter_spec(objs: list[SimObject], cfg: SceneConfig, clutter: ClutterConfig | None = None) -> mujoco.MjSpec:
    """The table, the camera and every object (bodies object_0..); with `clutter`, a pile's walls too."""
    if cfg.appearance != "plain":
        raise BenchError(f"--appearance {cfg.appearance}: clutter scenes have only the plain appearance so far")
    spec = base_spec(cfg)
    for i, obj in enumerate(objs):
        add_object(spec, obj, cfg.physics, name=object_body(i))
    if clutter is not None:
        _walls(spec, clutter)
    apply_contact_settings(spec, cfg.physics)
    return spec


def clutter_model_inputs(objs: list[SimObject], cfg: SceneConfig, walls: ClutterConfig | None = None) -> list:
    return ["clutter", [object_hash(o) for o in objs], [o.spec.id for o in objs], asdict(cfg),
            asdict(walls) if walls is not None else None]


def clutter_model(objs: list[SimObject], cfg: SceneConfig, walls: ClutterConfig | None = None) -> mujoco.MjModel:
    """The clutter scene's model, read from the model cache when it was compiled before (its
    spec is then never built)."""
    return _compiled(objs, cfg, walls, lambda: clutter_spec(objs, cfg, walls))


def build_clutter_model(objs: list[SimObject], cfg: SceneConfig,
                        walls: ClutterConfig | None = None) -> tuple[mujoco.MjSpec, mujoco.MjModel]:
    """The clutter scene's spec and its model (clutter_model, when the spec is not needed)."""
    spec = clutter_spec(objs, cfg, walls)
    return spec, _compiled(objs, cfg, walls, spec)


def _compiled(objs: list[SimObject], cfg: SceneConfig, walls: ClutterConfig | None,
              spec: mujoco.MjSpec | Callable[[], mujoco.MjSpec]) -> mujoco.MjModel:
    try:
        return compile_cached(spec, clutter_model_inputs(objs, cfg, walls))
    except Exception as exc:
        ids = ", ".join(o.spec.id for o in objs)
        raise BenchError(f"{ids}: MuJoCo cannot compile this clutter scene ({exc})".splitlines()[0]) from None


@dataclass
class BodyHandles:
    """Where each object of a clutter model lives: body ids, qpos and dof addresses."""
    bodies: list[int]
    qpos: list[int]
    dofs: list[int]

    @staticmethod
    def of(model: mujoco.MjModel, n: int) -> BodyHandles:
        bodies, qpos, dofs = [], [], []
        for i in range(n):
            bodies.append(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, object_body(i)))
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{object_body(i)}_free")
            qpos.append(int(model.jnt_qposadr[j]))
            dofs.append(int(model.jnt_dofadr[j]))
        return BodyHandles(bodies, qpos, dofs)


# Where an object that left the table is kept: far from everything, held up (gravcomp) and not
# colliding, so that the model stays the same while the scene loses objects.
PARK_X = 20.0


@dataclass
class ClutterScene:
    objs: list[SimObject]
    seed: int
    positions: list[np.ndarray]
    quats: list[np.ndarray]  # wxyz
    present: list[bool]  # False: taken away (carried to the drop zone, or off the table)
    settled: bool
    settle_time: float
    attempts: int
    config: SceneConfig
    clutter: ClutterConfig = field(default_factory=ClutterConfig)

    @property
    def ids(self) -> list[str]:
        return [o.spec.id for o in self.objs]

    def remaining(self) -> list[int]:
        return [i for i, p in enumerate(self.present) if p]

    def poses(self) -> list[dict | None]:
        return [{"pos": [float(x) for x in p], "quat_wxyz": [float(x) for x in q]} if on else None
                for p, q, on in zip(self.positions, self.quats, self.present)]


def place_objects(model: mujoco.MjModel, data: mujoco.MjData, scene: ClutterScene, handles: BodyHandles,
                  geoms_of: list[np.ndarray]) -> None:
    """Put every present object at its pose, and park the others (PARK_X) without collisions."""
    for i, (adr, body) in enumerate(zip(handles.qpos, handles.bodies)):
        on = scene.present[i]
        data.qpos[adr:adr + 3] = scene.positions[i] if on else (PARK_X + i, 0.0, 1.0)
        data.qpos[adr + 3:adr + 7] = scene.quats[i] if on else (1.0, 0.0, 0.0, 0.0)
        data.qvel[handles.dofs[i]:handles.dofs[i] + 6] = 0.0
        model.body_gravcomp[body] = 0.0 if on else 1.0
        g = geoms_of[i]
        hull = model.geom_group[g] != 2  # the visual mesh never collides
        model.geom_contype[g[hull]] = WORLD_CONTYPE if on else 0
        model.geom_conaffinity[g[hull]] = WORLD_CONAFFINITY if on else 0
    for i, obj in enumerate(scene.objs):
        vis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{object_body(i)}_visual")
        model.geom_rgba[vis] = obj.rgba
    mujoco.mj_forward(model, data)


def geoms_of_objects(model: mujoco.MjModel, handles: BodyHandles) -> list[np.ndarray]:
    return [np.flatnonzero(model.geom_bodyid == b) for b in handles.bodies]


def _drop_height(obj: SimObject, quat: np.ndarray) -> tuple[float, float]:
    """(lowest, highest) z of the mesh turned by `quat`, about its centre."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    z = (np.asarray(obj.mesh.vertices) @ R.reshape(3, 3).T)[:, 2]
    return float(z.min()), float(z.max())


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _pile_start(objs: list[SimObject], rng: np.random.Generator, clutter: ClutterConfig,
                drop_clearance: float) -> list[tuple[np.ndarray, np.ndarray]]:
    third = clutter.workspace / 6
    z, out = drop_clearance, []
    for obj in objs:
        quat = random_quaternion(rng)
        lo, hi = _drop_height(obj, quat)
        xy = rng.uniform(-third, third, size=2)
        out.append((np.array([xy[0], xy[1], z - lo]), quat))
        z += hi - lo + clutter.drop_gap
    return out


def _footprint(obj: SimObject) -> np.ndarray:
    """The upright object's outline on the table: the convex hull of its vertices seen from above."""
    from scipy.spatial import ConvexHull

    xy = np.asarray(obj.mesh.vertices)[:, :2]
    return xy[ConvexHull(xy).vertices]


def _turned(outline: np.ndarray, xy: np.ndarray, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return xy + outline @ np.array([[c, -s], [s, c]]).T


def _overlap(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    """Whether two convex footprints (corner arrays) come closer than `gap` along every axis of
    either (the separating-axis test, all axes at once)."""
    normals = []
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        n = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
        normals.append(n / np.linalg.norm(n, axis=1, keepdims=True))
    axes = np.concatenate(normals)
    pa, pb = a @ axes.T, b @ axes.T  # (vertices, axes)
    separated = (pa.max(axis=0) + gap <= pb.min(axis=0)) | (pb.max(axis=0) + gap <= pa.min(axis=0))
    return not bool(separated.any())


def _packed_start(objs: list[SimObject], rng: np.random.Generator, clutter: ClutterConfig,
                  drop_clearance: float) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """Upright objects at random yaws and spots, no two footprints (their upright bounding
    boxes, turned) within packed_gap; None when some object finds no room."""
    placed: list[np.ndarray] = []
    starts: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    half_ws = clutter.workspace / 2
    # the largest footprints first, while there is room for them
    outlines = [_footprint(o) for o in objs]
    order = sorted(range(len(objs)), key=lambda i: -float(np.ptp(outlines[i], axis=0).prod()))
    for i in order:
        for _ in range(clutter.placement_tries):
            yaw = float(rng.uniform(-np.pi, np.pi))
            xy = rng.uniform(-half_ws, half_ws, size=2)
            outline = _turned(outlines[i], xy, yaw)
            if np.abs(outline).max() <= half_ws and not any(_overlap(outline, c, clutter.packed_gap) for c in placed):
                break
        else:
            return None
        placed.append(outline)
        quat = _yaw_quat(yaw)
        lo, _ = _drop_height(objs[i], quat)
        starts[i] = (np.array([xy[0], xy[1], drop_clearance - lo]), quat)
    out = [starts[i] for i in range(len(objs))]
    return out


def _settle(model: mujoco.MjModel, data: mujoco.MjData, cfg: SceneConfig, objs: list[SimObject],
            handles: BodyHandles) -> tuple[bool, float]:
    hulls = [np.concatenate(o.hulls) for o in objs]
    return settle_bodies(model, data, cfg, handles.bodies, hulls, handles.dofs)


def make_clutter_scene(objs: list[SimObject], seed: int, cfg: SceneConfig, clutter: ClutterConfig,
                       model: mujoco.MjModel, walled: mujoco.MjModel | None = None) -> ClutterScene:
    """Start the objects as `clutter.kind` says from `seed`, settle them (module docstring);
    UnsettledScene when no start of max_drop_attempts comes to rest in view."""
    check_fits(objs, clutter)
    rng = np.random.default_rng(seed)
    n = len(objs)
    handles = BodyHandles.of(model, n)
    data = mujoco.MjData(model)
    total_t, why = 0.0, ""
    for attempt in range(1, cfg.max_drop_attempts + 1):
        if clutter.kind == "pile":
            start = _pile_start(objs, rng, clutter, cfg.drop_clearance)
        else:
            start = _packed_start(objs, rng, clutter, cfg.drop_clearance)
            if start is None:
                why = "no room for every footprint in the workspace"
                continue
        if clutter.kind == "pile":
            assert walled is not None
            wdata = mujoco.MjData(walled)
            for (pos, quat), adr in zip(start, handles.qpos):
                wdata.qpos[adr:adr + 3], wdata.qpos[adr + 3:adr + 7] = pos, quat
            mujoco.mj_forward(walled, wdata)
            settled, t = _settle(walled, wdata, cfg, objs, handles)
            total_t += t
            qpos = wdata.qpos.copy()
        else:
            qpos = np.zeros(model.nq)
            for (pos, quat), adr in zip(start, handles.qpos):
                qpos[adr:adr + 3], qpos[adr + 3:adr + 7] = pos, quat
        mujoco.mj_resetData(model, data)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        settled, t = _settle(model, data, cfg, objs, handles)
        total_t += t
        warns = warnings_raised(data)
        if warns or not np.isfinite(data.qpos).all():
            raise BenchError(f"{', '.join(o.spec.id for o in objs)}: unstable simulation while settling "
                             f"({', '.join(warns) or 'NaN'})")
        pos = [data.qpos[a:a + 3].copy() for a in handles.qpos]
        if settled and all(in_view(p, cfg) for p in pos):
            quats = [data.qpos[a + 3:a + 7] / np.linalg.norm(data.qpos[a + 3:a + 7]) for a in handles.qpos]
            return ClutterScene(objs, seed, pos, quats, [True] * n, True, total_t, attempt, cfg, clutter)
        why = "still moving" if not settled else "an object came to rest out of the camera's view"
    raise UnsettledScene(f"{clutter.kind} of {', '.join(o.spec.id for o in objs)} (scene seed {seed}): no rest in "
                         f"{cfg.max_drop_attempts} starts (last: {why})")


def settled_clutter_scene(objs: list[SimObject], seed: int, cfg: SceneConfig, clutter: ClutterConfig,
                          model: mujoco.MjModel, walled: mujoco.MjModel | None) -> ClutterScene:
    """make_clutter_scene, from the settled-scene cache when this exact scene was settled before
    (keyed like bench.sim.scene_cache: the models' keys, the config and the seed)."""
    if not cache_enabled("scene"):
        return make_clutter_scene(objs, seed, cfg, clutter, model, walled)
    base = model_key(clutter_model_inputs(objs, cfg, clutter))
    key = hashlib.sha256(f"{base}|{json.dumps(asdict(clutter), sort_keys=True)}|{int(seed)}".encode()).hexdigest()[:32]
    path = cache_root() / "scenes" / key[:2] / f"{key}.json"
    doc = load_entry(path, key, _doc, "a settled clutter scene")
    if doc is not None:
        if "unsettled" in doc:
            raise UnsettledScene(doc["unsettled"])
        n = len(objs)
        return ClutterScene(objs, seed, [np.array(p, float) for p in doc["pos"]],
                            [np.array(q, float) for q in doc["quat"]], [True] * n, True, doc["settle_time"],
                            doc["attempts"], cfg, clutter)
    try:
        scene = make_clutter_scene(objs, seed, cfg, clutter, model, walled)
        doc = {"pos": [p.tolist() for p in scene.positions], "quat": [q.tolist() for q in scene.quats],
               "settle_time": scene.settle_time, "attempts": scene.attempts}
    except UnsettledScene as exc:
        write_entry(path, key, json.dumps({"unsettled": str(exc)}).encode())
        raise
    write_entry(path, key, json.dumps(doc).encode())
    return scene


def _doc(data: bytes) -> dict:
    doc = json.loads(data)
    if "unsettled" in doc:
        return {"unsettled": str(doc["unsettled"])}
    if any(np.shape(p) != (3,) for p in doc["pos"]) or any(np.shape(q) != (4,) for q in doc["quat"]):
        raise ValueError("poses of the wrong shape")
    return doc
