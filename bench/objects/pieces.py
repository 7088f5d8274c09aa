"""Convex pieces that procedural objects are built from (the household and graded families): laid edge to
edge or overlapping, each piece is its own collision hull, so such objects need no CoACD."""

from __future__ import annotations

import numpy as np

from bench.lazy_import import lazy_import

trimesh = lazy_import("trimesh")  # imported at first use: a prepared object needs none of it

SECTORS = 16  # wall sectors around a revolved shape


def convex_piece(points: np.ndarray) -> trimesh.Trimesh:
    return trimesh.convex.convex_hull(np.asarray(points, float))


def ring_pieces(r_in: float, r_out: float, z0: float, z1: float, r_in1: float | None = None,
                r_out1: float | None = None, sectors: int = SECTORS) -> list[trimesh.Trimesh]:
    """A revolved wall between radii r_in..r_out at z0 (r_in1..r_out1 at z1), as convex sectors."""
    r_in1 = r_in if r_in1 is None else r_in1
    r_out1 = r_out if r_out1 is None else r_out1
    pieces = []
    for k in range(sectors):
        angles = 2 * np.pi * np.array([k, k + 1]) / sectors
        pts = [(r * np.cos(a), r * np.sin(a), z) for a in angles
               for r, z in ((r_in, z0), (r_out, z0), (r_in1, z1), (r_out1, z1))]
        pieces.append(convex_piece(pts))
    return pieces


def frustum_piece(radius: float, z0: float, z1: float, radius1: float | None = None) -> trimesh.Trimesh:
    """A solid frustum (a cylinder when radius1 is None) from z0 to z1."""
    radius1 = radius if radius1 is None else radius1
    a = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    pts = [(r * np.cos(t), r * np.sin(t), z) for r, z in ((radius, z0), (radius1, z1)) for t in a]
    return convex_piece(pts)


def box_piece(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=np.subtract(hi, lo))
    box.apply_translation(np.add(lo, hi) / 2)
    return box
