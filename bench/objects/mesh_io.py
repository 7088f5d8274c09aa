"""Load a mesh file, validate it and repair what is safe to repair."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from bench.errors import MeshError
from bench.lazy_import import lazy_import

trimesh = lazy_import("trimesh")  # imported at first use: a prepared object needs none of it

MESH_EXTENSIONS = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")


@dataclass
class LoadedMesh:
    mesh: trimesh.Trimesh
    # Pieces that are already convex (pybullet's random objects), or None.
    pieces: list[trimesh.Trimesh] | None
    repairs: list[str] = field(default_factory=list)


def _as_trimesh(loaded: object, path: str, scale: float) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """Concatenate whatever trimesh returned into one mesh and its parts."""
    if isinstance(loaded, trimesh.Scene):
        parts = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
    elif isinstance(loaded, trimesh.Trimesh):
        parts = [loaded]
    else:
        raise MeshError(path, f"not a triangle mesh (got {type(loaded).__name__})")
    parts = [p for p in parts if len(p.faces) > 0]
    if not parts:
        raise MeshError(path, "no triangles could be read (not a mesh, or an empty one)")
    for p in parts:
        _check_finite(p.vertices, path)
        if scale != 1.0:
            p.apply_scale(scale)
    mesh = parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)
    return mesh, parts


def _check_finite(vertices: np.ndarray, path: str) -> None:
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise MeshError(path, f"{int(bad.sum())} vertices are NaN or infinite")


def load_mesh(path: str, scale: float = 1.0, split_pieces: bool = False) -> LoadedMesh:
    """Read `path`, scale it and check it can be simulated.

    Raises MeshError with a one-line reason for every kind of bad input.
    """
    path = str(path)
    if not os.path.isfile(path):
        raise MeshError(path, "file not found")
    if os.path.getsize(path) == 0:
        raise MeshError(path, "empty file")
    ext = os.path.splitext(path)[1].lower()
    if ext not in MESH_EXTENSIONS:
        raise MeshError(path, f"unsupported mesh format '{ext}' (use {', '.join(MESH_EXTENSIONS)})")
    try:
        # process=False: validate the raw data first, repairs are done (and recorded) below.
        loaded = trimesh.load(
            path, process=False, force="scene" if split_pieces else None,
            split_object=split_pieces, group_material=not split_pieces,
            skip_materials=True,  # geometry only: textures are not rendered and need Pillow
        )
    except MeshError:
        raise
    except Exception as exc:  # trimesh raises many types for broken files
        raise MeshError(path, f"unreadable mesh ({type(exc).__name__}: {exc})".splitlines()[0]) from None
    mesh, parts = _as_trimesh(loaded, path, scale)
    if len(parts) == 1:
        parts = [mesh.copy()]

    repairs: list[str] = []
    n_vert = len(mesh.vertices)
    mesh.merge_vertices()
    if len(mesh.vertices) < n_vert:
        repairs.append(f"merged {n_vert - len(mesh.vertices)} duplicate vertices")
    n_face = len(mesh.faces)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    if len(mesh.faces) < n_face:
        repairs.append(f"removed {n_face - len(mesh.faces)} degenerate or duplicate faces")
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) < 4:
        raise MeshError(path, f"degenerate mesh ({len(mesh.faces)} usable faces)")

    extents = mesh.extents
    if float(extents.min()) <= 1e-9 * max(float(extents.max()), 1e-12):
        raise MeshError(path, f"zero volume: the mesh is flat (extents {np.round(extents, 6).tolist()})")
    try:
        hull_volume = float(mesh.convex_hull.volume)
    except Exception:
        raise MeshError(path, "degenerate geometry (no convex hull)") from None
    if not hull_volume > 0:
        raise MeshError(path, "zero volume")

    if mesh.is_watertight and not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        repairs.append("fixed inconsistent face winding")
    if mesh.is_watertight and mesh.volume < 0:
        mesh.invert()
        repairs.append("inverted inside-out faces")

    pieces = None
    if split_pieces:
        pieces = []
        for points in obj_piece_points(path):
            try:
                pieces.append(trimesh.convex.convex_hull(points * scale))
            except Exception:
                continue  # a flat piece adds no collision volume
        if not pieces:
            raise MeshError(path, "no usable convex piece")
    return LoadedMesh(mesh=mesh, pieces=pieces, repairs=repairs)


def obj_piece_points(path: str) -> list[np.ndarray]:
    """Vertices used by each `o`/`g` group of an OBJ file (trimesh merges groups that share
    a material, so the groups are read here directly)."""
    vertices: list[list[float]] = []
    groups: list[set[int]] = [set()]
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if line.startswith("v "):
                vertices.append([float(x) for x in line.split()[1:4]])
            elif line.startswith(("o ", "g ")):
                if groups[-1]:
                    groups.append(set())
            elif line.startswith("f "):
                n = len(vertices)
                for tok in line.split()[1:]:
                    i = int(tok.split("/")[0])
                    groups[-1].add(i - 1 if i > 0 else n + i)
    v = np.asarray(vertices, dtype=float)
    return [v[sorted(g)] for g in groups if len(g) >= 4]
