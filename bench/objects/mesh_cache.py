"""Loaded and validated meshes cached on disk, keyed by the file's bytes.

Loading a YCB mesh (parsing, merging vertices, the validation's hulls) takes about 45 ms;
the cached arrays load in 1-2 ms. The key is the file's content hash, the load options,
bench.cache.code_digest() and trimesh's version. A miss returns the mesh rebuilt from the
arrays it stores, exactly as a hit does, so both give the same object. Bad files are not
cached: they raise MeshError as load_mesh does. GRASPBENCH_MESH_CACHE=off turns it off.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import numpy as np

from bench.cache import cache_enabled, cache_root, code_digest, load_entry, write_entry
from bench.lazy_import import lazy_import
from bench.objects.mesh_io import LoadedMesh, load_mesh

trimesh = lazy_import("trimesh")  # imported at first use: a prepared object needs none of it


def _pack(loaded: LoadedMesh) -> dict[str, np.ndarray]:
    pieces = loaded.pieces or []
    arrays = {"vertices": np.asarray(loaded.mesh.vertices), "faces": np.asarray(loaded.mesh.faces),
              "has_pieces": np.array(loaded.pieces is not None), "repairs": np.array(json.dumps(loaded.repairs))}
    for i, p in enumerate(pieces):
        arrays[f"piece{i}_vertices"] = np.asarray(p.vertices)
        arrays[f"piece{i}_faces"] = np.asarray(p.faces)
    return arrays


def _unpack(z) -> LoadedMesh:
    def mesh(prefix: str) -> trimesh.Trimesh:
        return trimesh.Trimesh(z[f"{prefix}vertices"], z[f"{prefix}faces"], process=False)

    n = sum(1 for k in z.files if k.endswith("_faces") and k.startswith("piece"))
    pieces = [mesh(f"piece{i}_") for i in range(n)] if bool(z["has_pieces"]) else None
    return LoadedMesh(mesh(""), pieces, json.loads(str(z["repairs"])))


def load_mesh_cached(path: str, scale: float = 1.0, split_pieces: bool = False) -> LoadedMesh:
    if not cache_enabled("mesh"):
        return load_mesh(path, scale, split_pieces)
    try:
        content = Path(path).read_bytes()
    except OSError:
        return load_mesh(path, scale, split_pieces)  # its one-line error names the file
    h = hashlib.sha256(content)
    h.update(json.dumps([Path(path).suffix.lower(), scale, split_pieces, code_digest(), trimesh.__version__]).encode())
    key = h.hexdigest()[:32]
    entry = cache_root() / "meshes" / key[:2] / f"{key}.mesh"
    cached = load_entry(entry, key, _decode, "a mesh")
    if cached is not None:
        return cached
    buf = io.BytesIO()
    np.savez(buf, **_pack(load_mesh(path, scale, split_pieces)))
    data = buf.getvalue()
    write_entry(entry, key, data)
    return _decode(data)  # a miss gives what a hit would


def _decode(data: bytes) -> LoadedMesh:
    with np.load(io.BytesIO(data)) as z:
        return _unpack(z)
