"""Compiled MuJoCo models cached on disk as MJB files, so a worker that meets an object again
(every policy run after the first) loads it instead of compiling it (compiling computes
every mesh's convex hull: 20-35 ms per model here; loading the MJB takes 3 ms).

The key is what the caller built the spec from (the object's asset hash and id, the scene
and trial configs), bench.cache.code_digest() (so any code change is a new entry, never a
stale one) and MuJoCo's version. A loaded model is the compiled one byte for byte (its
MJB). GRASPBENCH_MODEL_CACHE=off turns it off.
"""

from __future__ import annotations

import hashlib
import json

import mujoco

from bench.cache import cache_enabled, cache_root, code_digest, write_atomic


def model_key(made_from: list) -> str:
    """The cache key of a model built from `made_from` by this code and this MuJoCo."""
    doc = json.dumps([made_from, code_digest(), mujoco.__version__], sort_keys=True, default=str)
    return hashlib.sha256(doc.encode()).hexdigest()[:32]


def compile_cached(spec: mujoco.MjSpec, made_from: list) -> mujoco.MjModel:
    """spec.compile(), or the same model from the cache; `made_from`: everything the spec
    was built from (JSON-able), which with the code and MuJoCo's version is the key."""
    if not cache_enabled("model"):
        return spec.compile()
    path = cache_root() / "models" / (key := model_key(made_from))[:2] / f"{key}.mjb"
    if path.is_file():
        try:
            return mujoco.MjModel.from_binary_path(str(path))
        except Exception:  # a corrupt entry is rebuilt
            path.unlink(missing_ok=True)
    model = spec.compile()
    write_atomic(path, lambda tmp: mujoco.mj_saveModel(model, str(tmp), None))
    return model
