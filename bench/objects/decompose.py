"""Convex decomposition with CoACD, cached on disk by content + parameters + version.

CoACD runs in a child process of its own (bench/objects/coacd_child.py, started with
subprocess), so that a hang or crash cannot take the harness down, and so that it runs the
same from the main process, a local worker (a daemonic process, which multiprocessing
forbids to have children) or a Ray actor. After `timeout_s`, or on any CoACD error, the
object falls back to its single convex hull (cheap, always valid, too fat for concave
objects) and the fallback is recorded with the object.

Processes that need the same decomposition at once (two workers, two objects made of the
same mesh) take a lock on its cache entry: the first runs CoACD and stores the hulls, the
others wait and read them. Whether computed or read, the hulls are the stored ones (float32
vertices), so a cold and a warm cache give the same object.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench.cache import cache_root, entry_lock, load_entry, warn, write_atomic, write_entry
from bench.objects.mesh_arrays import MeshArrays
from bench.provenance import installed_version

CHILD = Path(__file__).with_name("coacd_child.py")


@dataclass(frozen=True)
class DecompConfig:
    # threshold 0.08 and 16 hulls: enough to keep mug handles and bowl rims concave for
    # the fingers, at 5-20 s per YCB mesh here; the search settings are cut down from
    # CoACD's defaults (2-5x faster, same hull counts on the meshes we tried).
    threshold: float = 0.08
    max_convex_hull: int = 16
    preprocess_resolution: int = 30
    resolution: int = 1000
    mcts_iterations: int = 60
    mcts_max_depth: int = 2
    mcts_nodes: int = 15
    # Inert as set: CoACD caps a hull's vertices only when its `decimate` option is on, and it is
    # off here, so hulls keep every vertex (397 of the 78 YCB objects' 696 hulls have more than
    # 128; the largest, 16,931). The value stays because it is part of every cache key and of the
    # shipped decompositions' keys; turning the cap on changes collision shapes, so every baseline.
    max_ch_vertex: int = 128
    seed: int = 0
    timeout_s: float = 300.0

    def coacd_params(self) -> dict:
        return {k: v for k, v in asdict(self).items() if k != "timeout_s"}


@dataclass
class Decomposition:
    hulls: list[np.ndarray]  # vertices of each convex hull, (n, 3) float
    method: str  # "coacd" | "pieces" | "convex_hull_fallback"
    note: str = ""


def cache_dir() -> Path:
    return cache_root() / "coacd"


def cache_key(mesh: MeshArrays, cfg: DecompConfig) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    h.update(json.dumps(cfg.coacd_params(), sort_keys=True).encode())
    h.update(installed_version("coacd").encode())
    return h.hexdigest()[:32]


def hulls_bytes(dec: Decomposition) -> bytes:
    """The stored form of a decomposition (an .npz): float32 vertices, hull sizes, method, note."""
    buf = io.BytesIO()
    counts = np.array([len(h) for h in dec.hulls], dtype=np.int64)
    np.savez_compressed(buf, vertices=np.concatenate(dec.hulls).astype(np.float32), counts=counts,
                        method=np.array(dec.method), note=np.array(dec.note))
    return buf.getvalue()


def hulls_from_bytes(data: bytes) -> Decomposition:
    """Decode hulls_bytes(); ValueError when the arrays do not make a decomposition."""
    with np.load(io.BytesIO(data)) as z:
        vertices, counts = z["vertices"], z["counts"]
        method, note = str(z["method"]), str(z["note"])
    if counts.ndim != 1 or len(counts) == 0 or (counts < 4).any() or int(counts.sum()) != len(vertices) \
            or vertices.ndim != 2 or vertices.shape[1] != 3 or not np.isfinite(vertices).all():
        raise ValueError("its arrays do not make a set of convex hulls")
    hulls = [h.astype(np.float64) for h in np.split(vertices, np.cumsum(counts)[:-1])]
    return Decomposition(hulls=hulls, method=method, note=note)


def save_hulls(path: Path, dec: Decomposition) -> None:
    """A shipped decomposition (assets/decompositions): a plain .npz, written atomically."""
    data = hulls_bytes(dec)
    write_atomic(path, lambda tmp: tmp.write_bytes(data))


def load_hulls(path: Path) -> Decomposition:
    return hulls_from_bytes(Path(path).read_bytes())


def run_coacd(mesh: MeshArrays, cfg: DecompConfig) -> Decomposition:
    """CoACD's hulls for `mesh`, or its convex hull when CoACD fails or runs past the timeout."""
    with tempfile.TemporaryDirectory(prefix="graspbench-coacd-") as tmp:
        work = Path(tmp)
        np.savez(work / "mesh.npz", vertices=np.asarray(mesh.vertices, dtype=np.float64),
                 faces=np.asarray(mesh.faces, dtype=np.int64))
        (work / "params.json").write_text(json.dumps(cfg.coacd_params()))
        try:
            proc = subprocess.run([sys.executable, str(CHILD), str(work), str(os.getpid())], stdin=subprocess.DEVNULL,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=cfg.timeout_s)
        except subprocess.TimeoutExpired:
            return convex_hull_fallback(mesh, f"CoACD failed: timed out after {cfg.timeout_s:.0f} s")
        except OSError as exc:
            return convex_hull_fallback(mesh, f"CoACD failed: cannot start it ({exc})")
        if proc.returncode != 0 or not (work / "hulls.npz").is_file():
            lines = proc.stderr.decode(errors="replace").strip().splitlines()
            why = lines[-1] if lines else f"exit status {proc.returncode}"
            return convex_hull_fallback(mesh, f"CoACD failed: {why[:300]}")
        with np.load(work / "hulls.npz") as z:
            hulls = [np.asarray(h) for h in np.split(z["vertices"], np.cumsum(z["counts"])[:-1])]
    return Decomposition(hulls=hulls, method="coacd")


def convex_hull_fallback(mesh: MeshArrays, note: str) -> Decomposition:
    return Decomposition(hulls=[np.asarray(mesh.to_trimesh().convex_hull.vertices)], method="convex_hull_fallback",
                         note=note)


def _shipped(shipped: Path | None, key: str) -> Decomposition | None:
    path = shipped / f"{key}.npz" if shipped is not None else None
    if path is None or not path.is_file():
        return None
    try:
        return load_hulls(path)
    except Exception as exc:  # a damaged checkout: the cache or CoACD still gives the hulls
        warn(f"shipped decomposition {path} is unreadable ({type(exc).__name__}); using the cache or CoACD instead")
        return None


def _cached(path: Path, key: str) -> Decomposition | None:
    return load_entry(path, key, hulls_from_bytes, "a decomposition")


def decompose(mesh: MeshArrays, cfg: DecompConfig, shipped: Path | None = None,
              label: str = "") -> tuple[Decomposition, str]:
    """Hulls for `mesh`, and where they came from ("shipped", "cache" or "computed")."""
    key = cache_key(mesh, cfg)
    found = _shipped(shipped, key)
    if found is not None:
        return found, "shipped"
    path = cache_dir() / f"{key}.hulls"
    found = _cached(path, key)
    if found is not None:
        return found, "cache"
    with entry_lock(path):
        found = _cached(path, key)  # another process may have computed it while this one waited
        if found is not None:
            return found, "cache"
        # CoACD can take minutes on a large mesh: say so instead of going quiet (once per mesh).
        tqdm.write(f"CoACD: decomposing {label or 'mesh'} ({len(mesh.faces)} faces); cached for next time",
                   file=sys.stderr)
        data = hulls_bytes(run_coacd(mesh, cfg))
        write_entry(path, key, data)
    return hulls_from_bytes(data), "computed"
