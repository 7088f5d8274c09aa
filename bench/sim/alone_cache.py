"""The robot-free copy's object pose after N steps, cached on disk.

A trial judges a collision against the same scene simulated without the robot
(bench.sim.trial.state, `_alone_pose`): the scene model started from the settled pose at
rest and stepped as long as the trial has run when the approach ends. That course is a pure
function of the scene model, the settled pose and the number of steps, and in an open-loop
trial the number is the same for every grasp (the pre-grasp and approach times), so every
policy run on a set's scenes, every labelling candidate of an image and every repeat steps
the same course again (about 17 ms a trial, 5% of it on the UR5). It is stepped once and the
pose kept, as JSON with exact float round trips, so a cached pose gives bit-identical trials.

The key is the scene model's cache key (bench.sim.scene_cache.scene_key: object, SceneConfig,
the source of every bench/ module, MuJoCo's version), the settled pose's exact floats and the
step count. GRASPBENCH_ALONE_CACHE=off turns it off.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable

import numpy as np

from bench.cache import cache_enabled, cache_root, load_entry, write_entry
from bench.sim.scene import Scene

Pose = tuple[np.ndarray, np.ndarray]  # the body's centre of mass (xipos) and its free joint's quaternion (wxyz)


def alone_key(scene_model_key: str, scene: Scene, steps: int) -> str:
    pose = json.dumps([scene.object_pos.tolist(), scene.object_quat.tolist()])  # repr: exact floats
    return hashlib.sha256(f"{scene_model_key}|{pose}|{int(steps)}".encode()).hexdigest()[:32]


def cached_alone_pose(scene_model_key: str, scene: Scene, steps: int, step: Callable[[], Pose]) -> Pose:
    """step() (the copy stepped `steps` times from `scene`'s settled pose), or the pose it
    gave before for this scene model, pose and step count."""
    if not cache_enabled("alone"):
        return step()
    key = alone_key(scene_model_key, scene, steps)
    path = cache_root() / "alone" / key[:2] / f"{key}.json"
    doc = load_entry(path, key, _pose_doc, "a robot-free pose")
    if doc is not None:
        return np.array(doc["pos"], dtype=float), np.array(doc["quat"], dtype=float)
    pos, quat = step()
    write_entry(path, key, json.dumps({"pos": pos.tolist(), "quat": quat.tolist()}).encode())
    return pos, quat


def _pose_doc(data: bytes) -> dict:
    doc = json.loads(data)
    if np.shape(doc["pos"]) != (3,) or np.shape(doc["quat"]) != (4,):
        raise ValueError("pose of the wrong shape")
    return doc
