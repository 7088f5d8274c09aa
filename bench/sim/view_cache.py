"""The fixed camera's view of a trial's start, cached on disk.

A trial starts from a settled scene with the robot parked, and the fixed camera's view of that
state (RGB, depth, the object's mask, and with --depth stereo the depth the stereo head
measures) is a pure function of the trial model, the state it is drawn in and the camera: every
policy run on a set's scenes draws the same views again. Drawing one costs 25 ms an observation
on these CPUs (92 ms with stereo depth), and the first in a process creates a GL context
(100-250 ms) and each object's MjrContext (about 10 ms, its meshes uploaded); a run on cached
views does neither. The view is stored as the renderer gave it (its arrays, losslessly
compressed: about 90 KB a 320 px view), so a cached view gives byte-identical observations,
plans and trials. Only the callers that draw the same start again ask for it (`bench run`'s
trials, `bench eval-rect`'s rectangles); a data set's images are drawn once and written anyway.

The key is the trial model's cache key (bench.sim.model_cache.model_key: object, scene and trial
configs, the source of every bench/ module, MuJoCo's version), the exact poses drawn (every body's,
geom's, site's, camera's and light's), the scene's seed (its looks), the stereo head and the GL
backend. A view is what
this machine's GL drew: entries are never shared between machines (the cache is local), and
GRASPBENCH_VIEW_CACHE=off draws every view (after a graphics driver upgrade, say).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zlib
from collections.abc import Callable
from dataclasses import asdict

import mujoco
import numpy as np

from bench.cache import cache_enabled, cache_root, load_entry, write_entry
from bench.policy import Observation


# What a frame is drawn from in MjData: the poses mj_kinematics computed (the qpos alone would not do:
# after mj_step they lag it by one step), of bodies, geoms, sites, cameras and lights.
_DRAWN_FROM = ("xpos", "xquat", "geom_xpos", "geom_xmat", "site_xpos", "site_xmat", "cam_xpos", "cam_xmat",
               "light_xpos", "light_xdir")


def view_key(model_key: str, data: mujoco.MjData, seed: int | None, stereo: object | None) -> str:
    """The key of the view of `data` in the model of `model_key`, for the scene of `seed` (its
    looks) and the stereo head `stereo` (None: perfect depth)."""
    state = hashlib.sha256()
    for name in _DRAWN_FROM:
        state.update(np.ascontiguousarray(getattr(data, name), np.float64).tobytes())
    doc = json.dumps([model_key, state.hexdigest(), seed, asdict(stereo) if stereo is not None else None,
                      os.environ.get("MUJOCO_GL", "")], sort_keys=True, default=str)
    return hashlib.sha256(doc.encode()).hexdigest()[:32]


def cached_view(key: str, draw: Callable[[], Observation]) -> Observation:
    """draw(), or the observation it gave before under `key` (its arrays and meta; K, pose and
    geometry as draw() set them are stored too, so nothing is recomputed differently)."""
    if not cache_enabled("view"):
        return draw()
    path = cache_root() / "views" / key[:2] / f"{key}.npz"
    cached = load_entry(path, key, _decode, "a camera view")
    if cached is not None:
        return cached
    obs = draw()
    payload = _encode(obs)
    if payload is not None:
        write_entry(path, key, payload)
    return obs


def _encode(obs: Observation) -> bytes | None:
    """The view's bytes; None for one that would not read back the same (it is drawn every time)."""
    if obs.geometry is not None:
        raise ValueError("a view is cached before its geometry is set")  # geometry is the gripper's, not the view's
    buf = io.BytesIO()
    arrays = {"rgb": obs.rgb, "depth": obs.depth, "K": obs.K, "cam_pose": obs.cam_pose}
    if obs.mask is not None:
        arrays["mask"] = obs.mask
    extra = {k: v for k, v in obs.meta.items() if isinstance(v, np.ndarray)}
    plain = {k: v for k, v in obs.meta.items() if k not in extra}
    try:
        text = json.dumps(plain)  # in its own order: a record that writes meta writes it as drawn
    except TypeError:
        return None
    if json.loads(text) != plain:  # a tuple, a numpy scalar: not the same after a round trip
        return None
    arrays.update({f"meta_{k}": v for k, v in extra.items()})
    np.savez(buf, meta_json=np.frombuffer(text.encode(), np.uint8), **arrays)
    # zlib's fastest level: a 320 px view's 820 KB in 89 KB, 3 ms to pack and 2 to unpack here
    # (level 6 saves a quarter more in twice the time)
    return zlib.compress(buf.getvalue(), 1)


def _decode(data: bytes) -> Observation:
    with np.load(io.BytesIO(zlib.decompress(data)), allow_pickle=False) as z:
        meta = json.loads(bytes(z["meta_json"]).decode())
        meta.update({k[len("meta_"):]: z[k] for k in z.files if k.startswith("meta_") and k != "meta_json"})
        return Observation(rgb=z["rgb"], depth=z["depth"], mask=z["mask"] if "mask" in z.files else None,
                           K=z["K"], cam_pose=z["cam_pose"], meta=meta)
