"""A triangle mesh as plain arrays: what the simulation reads of an object's visual mesh.

A SimObject holds its mesh this way rather than as a trimesh.Trimesh, so that an object read
back from the prepared-object cache (bench.objects.prepared) needs no trimesh at all;
`to_trimesh()` gives the library's mesh where geometry is computed (bench difficulty, CoACD's
fallback hull).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class MeshArrays:
    vertices: np.ndarray  # (n, 3) float64
    faces: np.ndarray  # (m, 3) int64

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3): the corners of the box around the vertices the faces use (as trimesh's bounds)."""
        used = self.vertices[np.unique(self.faces)] if len(self.faces) else self.vertices
        return np.array([used.min(axis=0), used.max(axis=0)])

    @property
    def extents(self) -> np.ndarray:
        lo, hi = self.bounds
        return hi - lo

    def to_trimesh(self):
        """The same mesh as a trimesh.Trimesh (unprocessed: the same vertices and faces)."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    @staticmethod
    def of(mesh) -> MeshArrays:
        """The arrays of a trimesh.Trimesh (or anything with vertices and faces)."""
        return MeshArrays(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64))
