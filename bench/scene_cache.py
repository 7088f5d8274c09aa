"""Settled scenes cached on disk, so that every policy run on a set settles its scenes once.

A settled scene is a pure function of the compiled scene model (its MJB bytes: every mesh,
mass, friction and solver setting), the seed, the SceneConfig and the settling code, and
all of them are in the key, with MuJoCo's version: a change to any of them is a new entry,
never a stale one. Only the outcome is stored (the object's pose, or why it never came to
rest), as JSON with exact float round trips, so a cached scene gives bit-identical trials.
GRASPBENCH_SCENE_CACHE=off turns it off.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
from dataclasses import asdict

import mujoco
import numpy as np

from bench import scene as scene_module
from bench.objects.asset import SimObject
from bench.objects.decompose import cache_dir
from bench.scene import Scene, SceneConfig, UnsettledScene, make_scene

_CODE = hashlib.sha256("".join(inspect.getsource(f) for f in (
    scene_module.make_scene, scene_module.settle, scene_module.in_view, scene_module.random_quaternion,
    scene_module._drop_height)).encode()).hexdigest()


def model_digest(model: mujoco.MjModel) -> str:
    buf = np.zeros(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return hashlib.sha256(buf.tobytes()).hexdigest()


def _enabled() -> bool:
    return os.environ.get("GRASPBENCH_SCENE_CACHE", "on").lower() not in ("off", "0", "false", "no")


def settled_scene(obj: SimObject, seed: int, cfg: SceneConfig, model: mujoco.MjModel, digest: str) -> Scene:
    """make_scene(obj, seed, cfg, model), from the cache when this exact scene was settled
    before; `digest` is model_digest(model) (computed once per object)."""
    if not _enabled():
        return make_scene(obj, seed, cfg, model)
    key = hashlib.sha256(json.dumps([digest, seed, asdict(cfg), _CODE, mujoco.__version__],
                                    sort_keys=True, default=str).encode()).hexdigest()[:32]
    path = cache_dir().parent / "scenes" / key[:2] / f"{key}.json"
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        doc = None
    if doc is not None:
        if "unsettled" in doc:
            raise UnsettledScene(doc["unsettled"])
        return Scene(obj=obj, seed=seed, object_pos=np.array(doc["pos"]), object_quat=np.array(doc["quat"]),
                     settled=doc["settled"], settle_time=doc["settle_time"], attempts=doc["attempts"], config=cfg)
    try:
        scene = make_scene(obj, seed, cfg, model)
        doc = {"pos": scene.object_pos.tolist(), "quat": scene.object_quat.tolist(), "settled": scene.settled,
               "settle_time": scene.settle_time, "attempts": scene.attempts}
    except UnsettledScene as exc:
        doc, scene = {"unsettled": str(exc)}, exc
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(doc))
    os.replace(tmp, path)  # atomic: workers settling the same scene write the same bytes
    if isinstance(scene, UnsettledScene):
        raise scene
    return scene
