"""Objects validated, normalised and weighed, cached on disk: everything build_object computes with
trimesh before the decomposition (the normalised mesh as arrays, its convex pieces, the repairs,
the scale and the mass properties).

A worker that meets an object it has prepared before reads these arrays (~2 ms) instead of
rebuilding a trimesh mesh, testing it for watertightness and integrating its inertia (~25 ms a
YCB object here), and it never imports trimesh (~0.7 s). The key is the spec (all but its set's
name), the NormalizeConfig, the source file's bytes (a procedural source: its name, the generator
being code), bench.cache.code_digest() and trimesh's version. A miss returns what a hit would (the
stored arrays decoded). Bad meshes are not cached: they raise MeshError every time.
GRASPBENCH_PREPARED_CACHE=off turns it off.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from bench.cache import cache_enabled, cache_root, code_digest, load_entry, write_entry
from bench.objects.mesh_arrays import MeshArrays
from bench.objects.normalize import MassProperties, NormalizeConfig
from bench.objects.sets import ObjectSpec
from bench.provenance import installed_version


@dataclass(frozen=True)
class PreparedObject:
    mesh: MeshArrays  # metres, bounding-box centre at the origin
    piece_vertices: list[np.ndarray] | None  # the file's convex pieces (used as hulls), or None
    repairs: list[str]
    scale: float
    mass: MassProperties


def prepared_key(spec: ObjectSpec, ncfg: NormalizeConfig) -> str:
    source = spec.source
    if ":" not in source or Path(source).is_file():  # a file (a Windows drive letter has a colon too)
        try:
            source = hashlib.sha256(Path(source).read_bytes()).hexdigest()
        except OSError:
            source = f"unreadable:{source}"  # never stored: preparing it raises MeshError
    made_from = {k: v for k, v in asdict(spec).items() if k != "set_name"}
    doc = json.dumps([made_from, source, asdict(ncfg), code_digest(), installed_version("trimesh")], sort_keys=True)
    return hashlib.sha256(doc.encode()).hexdigest()[:32]


def prepared_object(spec: ObjectSpec, ncfg: NormalizeConfig,
                    prepare: Callable[[ObjectSpec, NormalizeConfig], PreparedObject]) -> PreparedObject:
    """prepare(spec, ncfg), or the same arrays from the cache."""
    if not cache_enabled("prepared"):
        return prepare(spec, ncfg)
    key = prepared_key(spec, ncfg)
    entry = cache_root() / "prepared" / key[:2] / f"{key}.npz"
    cached = load_entry(entry, key, _decode, "a prepared object")
    if cached is not None:
        return cached
    data = _encode(prepare(spec, ncfg))
    write_entry(entry, key, data)
    return _decode(data)  # a miss gives what a hit would


def _encode(p: PreparedObject) -> bytes:
    arrays = {"vertices": np.asarray(p.mesh.vertices, np.float64), "faces": np.asarray(p.mesh.faces, np.int64)}
    for i, v in enumerate(p.piece_vertices or []):
        arrays[f"piece{i}"] = np.asarray(v, np.float64)
    # Floats through JSON round-trip exactly (repr), so a hit is the miss's object bit for bit.
    meta = {"pieces": None if p.piece_vertices is None else len(p.piece_vertices), "repairs": p.repairs,
            "scale": p.scale, "mass": asdict(p.mass)}
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), **arrays)
    return buf.getvalue()


def _decode(data: bytes) -> PreparedObject:
    with np.load(io.BytesIO(data)) as z:
        meta = json.loads(str(z["meta"]))
        pieces = None if meta["pieces"] is None else [z[f"piece{i}"] for i in range(meta["pieces"])]
        mesh = MeshArrays(z["vertices"], z["faces"])
    m = meta["mass"]
    mass = MassProperties(mass=m["mass"], source=m["source"], com=tuple(m["com"]), inertia=tuple(m["inertia"]),
                          iquat=tuple(m["iquat"]))
    return PreparedObject(mesh, pieces, list(meta["repairs"]), meta["scale"], mass)
