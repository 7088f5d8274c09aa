"""Compiled MuJoCo models cached on disk as MJB files, so a worker that meets an object again
(every policy run after the first) loads it instead of compiling it (compiling computes
every mesh's convex hull: 20-35 ms per model here; loading the MJB takes 1-15 ms).

The key is what the caller built the spec from (the object's asset hash and id, the scene
and trial configs), bench.cache.code_digest() (so any code change is a new entry, never a
stale one) and MuJoCo's version. A loaded model is the compiled one byte for byte (its
MJB). GRASPBENCH_MODEL_CACHE=off turns it off.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from bench.cache import cache_enabled, cache_root, code_digest, load_entry, write_entry


def model_key(made_from: list) -> str:
    """The cache key of a model built from `made_from` by this code and this MuJoCo."""
    doc = json.dumps([made_from, code_digest(), mujoco.__version__], sort_keys=True, default=str)
    return hashlib.sha256(doc.encode()).hexdigest()[:32]


def is_cached(made_from: list) -> bool:
    """Whether the model of `made_from` has an entry (not yet checked: a damaged one is found,
    reported and rebuilt when it is read)."""
    return cache_enabled("model") and _entry_path(model_key(made_from)).is_file()


def _entry_path(key: str) -> Path:
    return cache_root() / "models" / key[:2] / f"{key}.mjb"


def compile_cached(spec: mujoco.MjSpec | Callable[[], mujoco.MjSpec], made_from: list) -> mujoco.MjModel:
    """spec.compile(), or the same model from the cache; `made_from`: everything the spec
    was built from (JSON-able), which with the code and MuJoCo's version is the key. `spec`
    may be a function that builds it, called only on a miss (building a trial's spec costs
    5-10 ms an object, as much as reading the model)."""
    def compiled() -> mujoco.MjModel:
        return (spec() if callable(spec) else spec).compile()

    if not cache_enabled("model"):
        return compiled()
    path = _entry_path(key := model_key(made_from))
    cached = load_entry(path, key, _from_mjb, "a MuJoCo model")
    if cached is not None:
        return cached
    model = compiled()
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    write_entry(path, key, buf.tobytes())
    return model


def _from_mjb(data: bytes) -> mujoco.MjModel:
    # Through a temporary file: MuJoCo reads a file 3-5x faster than the same bytes handed over
    # as a virtual file (a 13 MB model: 8 ms against 45 here), and the model is the same, byte for byte.
    try:
        with tempfile.NamedTemporaryFile(suffix=".mjb") as tmp:
            tmp.write(data)
            tmp.flush()
            return mujoco.MjModel.from_binary_path(tmp.name)
    except OSError:  # no writable temporary folder
        return mujoco.MjModel.from_binary_path("model.mjb", {"model.mjb": data})
