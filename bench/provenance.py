"""Where a result came from: package versions, the git commit, and content hashes of the
objects that were simulated, so two results can be checked to come from the same code,
physics and assets."""

from __future__ import annotations

import functools
import hashlib
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

PACKAGES = ("graspbench", "mujoco", "coacd", "trimesh", "numpy", "torch", "opencv-python-headless")


@functools.cache
def installed_version(package: str) -> str:
    """The installed version of `package` ("not installed" when it is not). Kept per process:
    it cannot change under a running process, and each lookup reads the package's metadata
    from disk (2 ms; cache keys ask for it per object)."""
    try:
        return version(package)
    except PackageNotFoundError:
        return "not installed"


def package_versions() -> dict[str, str]:
    return {p: installed_version(p) for p in PACKAGES}


def git_commit() -> str:
    try:
        here = Path(__file__).resolve().parent
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        # results/ is output, not code: writing a run there does not make the code dirty
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!results"],
                               cwd=here.parent, capture_output=True, text=True, timeout=5)
        if sha.returncode != 0:
            return "unknown"
        return sha.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def object_hash(obj) -> str:
    """sha256 (16 hex digits) of what the simulation uses of an object (a bench.objects
    SimObject): the normalised mesh, the collision hulls, the mass and inertia. Kept on the
    object: the model and scene caches and the trial record all ask for it."""
    if getattr(obj, "_asset_hash", None):
        return obj._asset_hash
    h = hashlib.sha256()
    # Vertices at float32, the precision MuJoCo stores meshes in (and the decomposition cache
    # keeps), so a freshly computed and a cached decomposition hash alike.
    for a in (obj.mesh.vertices, *obj.hulls):
        arr = np.ascontiguousarray(np.asarray(a, np.float32))
        h.update(str(arr.shape).encode())
        h.update(arr.tobytes())
    h.update(np.ascontiguousarray(np.asarray(obj.mesh.faces, np.int64)).tobytes())
    m = obj.mass
    h.update(np.asarray([m.mass, *m.com, *m.inertia, *m.iquat], np.float64).tobytes())
    obj._asset_hash = h.hexdigest()[:16]
    return obj._asset_hash


def objects_hash(hashes: dict[str, str]) -> str:
    """One hash over a run's per-object hashes (order-free)."""
    return hashlib.sha256("".join(f"{k}={v};" for k, v in sorted(hashes.items())).encode()).hexdigest()[:16]


def provenance() -> dict:
    return {"versions": package_versions(), "git_commit": git_commit()}
