"""Settled scenes cached on disk, so that every policy run on a set settles its scenes once.

A settled scene is a pure function of the scene model, the seed, the SceneConfig and the
settling code. The key is the scene model's own cache key (bench.sim.model_cache: the object's
asset hash and id, the SceneConfig, the source of every bench/ module, MuJoCo's version)
and the seed: a change to any of them is a new entry, never a stale one. Only the outcome is stored (the object's pose, or why it never came to
rest), as JSON with exact float round trips, so a cached scene gives bit-identical trials.
GRASPBENCH_SCENE_CACHE=off turns it off.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable

import mujoco
import numpy as np

from bench.cache import cache_enabled, cache_root, load_entry, write_entry
from bench.objects.asset import SimObject
from bench.sim.model_cache import model_key
from bench.sim.scene import Scene, SceneConfig, UnsettledScene, make_scene, scene_model_inputs


def scene_key(obj: SimObject, cfg: SceneConfig) -> str:
    """The part of the key shared by an object's scenes (computed once per object)."""
    return model_key(scene_model_inputs(obj, cfg))


def settled_scene(obj: SimObject, seed: int, cfg: SceneConfig,
                  model: mujoco.MjModel | Callable[[], mujoco.MjModel], object_key: str) -> Scene:
    """make_scene(obj, seed, cfg, model), from the cache when this exact scene was settled
    before; `object_key` is scene_key(obj, cfg). `model` may be a function giving it: it is
    then called only when the scene must be settled."""
    model_of = model if callable(model) else lambda: model
    if not cache_enabled("scene"):
        return make_scene(obj, seed, cfg, model_of())
    key = hashlib.sha256(f"{object_key}|{int(seed)}".encode()).hexdigest()[:32]
    path = cache_root() / "scenes" / key[:2] / f"{key}.json"
    doc = load_entry(path, key, _scene_doc, "a settled scene")
    if doc is not None:
        if "unsettled" in doc:
            raise UnsettledScene(str(doc["unsettled"]))
        return Scene(obj=obj, seed=seed, object_pos=np.array(doc["pos"], dtype=float),
                     object_quat=np.array(doc["quat"], dtype=float), settled=doc["settled"],
                     settle_time=doc["settle_time"], attempts=doc["attempts"], config=cfg)
    try:
        scene = make_scene(obj, seed, cfg, model_of())
        doc = {"pos": scene.object_pos.tolist(), "quat": scene.object_quat.tolist(), "settled": scene.settled,
               "settle_time": scene.settle_time, "attempts": scene.attempts}
    except UnsettledScene as exc:
        doc, scene = {"unsettled": str(exc)}, exc
    write_entry(path, key, json.dumps(doc).encode())
    if isinstance(scene, UnsettledScene):
        raise scene
    return scene


def _scene_doc(data: bytes) -> dict:
    """The stored outcome (JSON floats round-trip exactly): why it never came to rest, or its
    pose; ValueError when it is neither."""
    doc = json.loads(data)
    if "unsettled" in doc:
        return {"unsettled": str(doc["unsettled"])}
    if np.shape(doc["pos"]) != (3,) or np.shape(doc["quat"]) != (4,) or not isinstance(doc["attempts"], int):
        raise ValueError("pose of the wrong shape")
    return {k: doc[k] for k in ("pos", "quat", "settled", "settle_time", "attempts")}
