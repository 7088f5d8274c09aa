"""Convex decomposition with CoACD, cached on disk by content + parameters + version.

CoACD runs in a child process so that a hang or crash cannot take the harness down: after
`timeout_s`, or on any CoACD error, the object falls back to its single convex hull (cheap,
always valid, too fat for concave objects) and the fallback is recorded with the object.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import sys
from dataclasses import asdict, dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
import trimesh
from tqdm import tqdm

from bench.cache import cache_root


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
    max_ch_vertex: int = 128
    seed: int = 0
    timeout_s: float = 300.0


@dataclass
class Decomposition:
    hulls: list[np.ndarray]  # vertices of each convex hull, (n, 3) float
    method: str  # "coacd" | "pieces" | "convex_hull_fallback"
    note: str = ""


def cache_dir() -> Path:
    return cache_root() / "coacd"


def cache_key(mesh: trimesh.Trimesh, cfg: DecompConfig) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    params = {k: v for k, v in asdict(cfg).items() if k != "timeout_s"}
    h.update(json.dumps(params, sort_keys=True).encode())
    h.update(version("coacd").encode())
    return h.hexdigest()[:32]


def save_hulls(path: Path, dec: Decomposition) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    counts = np.array([len(h) for h in dec.hulls], dtype=np.int64)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, vertices=np.concatenate(dec.hulls).astype(np.float32), counts=counts,
                        method=np.array(dec.method), note=np.array(dec.note))
    os.replace(tmp, path)  # atomic: an interrupted write never leaves a half file


def load_hulls(path: Path) -> Decomposition:
    with np.load(path) as z:
        splits = np.cumsum(z["counts"])[:-1]
        hulls = [h.astype(np.float64) for h in np.split(z["vertices"], splits)]
        return Decomposition(hulls=hulls, method=str(z["method"]), note=str(z["note"]))


def _coacd_child(vertices: np.ndarray, faces: np.ndarray, cfg: DecompConfig, conn) -> None:
    try:
        import coacd

        coacd.set_log_level("error")
        params = {k: v for k, v in asdict(cfg).items() if k != "timeout_s"}
        parts = coacd.run_coacd(coacd.Mesh(vertices, faces), **params)
        conn.send(("ok", [np.asarray(v, dtype=np.float64) for v, _ in parts]))
    except BaseException as exc:  # report, never hang the parent
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def run_coacd(mesh: trimesh.Trimesh, cfg: DecompConfig) -> Decomposition:
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_coacd_child, args=(mesh.vertices, mesh.faces, cfg, child), daemon=True)
    proc.start()
    child.close()
    status, payload = "error", "no result"
    if parent.poll(cfg.timeout_s):
        try:
            status, payload = parent.recv()
        except EOFError:
            status, payload = "error", "CoACD process died"
    else:
        status, payload = "error", f"timed out after {cfg.timeout_s:.0f} s"
    proc.join(1.0)
    if proc.is_alive():
        proc.kill()
        proc.join()
    if status == "ok" and payload:
        return Decomposition(hulls=payload, method="coacd")
    return convex_hull_fallback(mesh, f"CoACD failed: {payload}")


def convex_hull_fallback(mesh: trimesh.Trimesh, note: str) -> Decomposition:
    return Decomposition(hulls=[np.asarray(mesh.convex_hull.vertices)], method="convex_hull_fallback", note=note)


def decompose(mesh: trimesh.Trimesh, cfg: DecompConfig, shipped: Path | None = None,
              label: str = "") -> tuple[Decomposition, str]:
    """Hulls for `mesh`, and where they came from ("shipped", "cache" or "computed")."""
    key = cache_key(mesh, cfg)
    if shipped is not None and (shipped / f"{key}.npz").is_file():
        return load_hulls(shipped / f"{key}.npz"), "shipped"
    cached = cache_dir() / f"{key}.npz"
    if cached.is_file():
        try:
            return load_hulls(cached), "cache"
        except Exception:
            cached.unlink(missing_ok=True)  # a corrupt cache entry is recomputed
    # CoACD can take minutes on a large mesh: say so instead of going quiet (once per mesh).
    tqdm.write(f"CoACD: decomposing {label or 'mesh'} ({len(mesh.faces)} faces); cached for next time", file=sys.stderr)
    dec = run_coacd(mesh, cfg)
    save_hulls(cached, dec)
    return dec, "computed"
