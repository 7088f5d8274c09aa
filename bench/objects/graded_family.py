"""The graded family (the `graded-pool` set): seeded procedural shapes whose complexity is pushed up step by step, the pool
from which the graded evaluation and training sets are drawn (bench difficulty grades them).

An id is `graded_<level>_<index>` (level 0-6, index 0-99): its proportions are drawn from the id
(sha256-seeded, as `household`) and its level says how many features are added to a base body:
- level 0: a superquadric body alone (exponents from rounded box to octahedron-like, any aspect);
- each level adds one feature of a seeded draw, features never repeating: a second body stacked on top
  through a narrow waist, a flare (a wide frustum at the foot or the top), a D-shaped handle, an arm that turns
  the profile into an L or a T, a hollow (the body replaced by a wall of sectors around a hole), a thin fin, and
  a side lump (the shape becomes asymmetric).
Like `household`, every object is built from convex pieces laid edge to edge, so its collision hulls are the
pieces themselves (no CoACD) and its rendered mesh is the pieces together.

Size: the `graspable` profile (bench.objects.units: the longest side 8-30 cm from the id, the middle extent at
most 8 cm). Seen from above in any resting pose, the smaller of the two extents in view is at most the middle
extent, so every object offers an opening within the gripper's 10 cm stroke; whether a grasp there holds is
what `bench difficulty` measures (docs/objects.md, The graded sets, says how often none holds). Mass follows
Jacquard's rule as for every sized set (bench.objects.normalize); the centre of mass and the inertia come from
the pieces' volume at uniform density, so a lump or an arm moves the centre of mass off the body's axis (where
pieces overlap, the overlap counts twice: at most a few per cent of the volume).
"""

from __future__ import annotations

import hashlib

import numpy as np

from bench.lazy_import import lazy_import
from bench.objects.pieces import box_piece, convex_piece, frustum_piece, ring_pieces

trimesh = lazy_import("trimesh")  # imported at first use: a prepared object needs none of it

LEVELS = 7  # 0 (a body alone) to 6 (six features)
PER_LEVEL = 100  # ids graded_<level>_000..099 are valid shapes
POOL_PER_LEVEL = 20  # the graded-pool set: the first 20 of each level, 140 objects, labelled in about half an hour on 2 cores
FEATURES = ("waist", "flare", "handle", "arm", "hollow", "fin", "lump")


def graded_ids(per_level: int = POOL_PER_LEVEL) -> list[str]:
    return [f"graded_{level}_{i:03d}" for level in range(LEVELS) for i in range(per_level)]


def graded_level(object_id: str) -> int:
    """The id's level; KeyError for an id outside the family."""
    parts = object_id.split("_")
    if len(parts) != 3 or parts[0] != "graded" or not parts[1].isdigit() or not parts[2].isdigit():
        raise KeyError(object_id)
    level, index = int(parts[1]), int(parts[2])
    if not (0 <= level < LEVELS and 0 <= index < PER_LEVEL):
        raise KeyError(object_id)
    return level


def _superquadric(a: float, b: float, c: float, e1: float, e2: float, z0: float) -> trimesh.Trimesh:
    """The convex hull of a superellipsoid's surface points (half-axes a, b, c; exponents e1 for the
    vertical profile and e2 for the horizontal one, 0.3 a rounded box to 1.5 pinched), its base at z0."""
    u = np.linspace(-np.pi / 2, np.pi / 2, 13)
    v = np.linspace(-np.pi, np.pi, 24, endpoint=False)
    uu, vv = np.meshgrid(u, v)

    def f(w: np.ndarray, e: float) -> np.ndarray:
        return np.sign(w) * np.abs(w) ** e

    x = a * f(np.cos(uu), e1) * f(np.cos(vv), e2)
    y = b * f(np.cos(uu), e1) * f(np.sin(vv), e2)
    z = c * f(np.sin(uu), e1) + c + z0
    # The poles repeat one point per v and pinched exponents crowd points together: merged to 1e-6
    # first, or qhull leaves slivers that break the hull's watertightness.
    points = np.unique(np.round(np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1), 6), axis=0)
    return convex_piece(points)


def graded_pieces(object_id: str) -> list[trimesh.Trimesh]:
    """The object's convex pieces, z up, about 1 across its longest dimension before sizing.
    Raises KeyError for an id that is not `graded_<level>_<index>`."""
    level = graded_level(object_id)
    digest = hashlib.sha256(f"graded|{object_id}".encode()).digest()
    rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
    a, b = 0.5 * rng.uniform(0.3, 1.0), 0.5 * rng.uniform(0.3, 1.0)  # half-widths
    c = 0.5 * rng.uniform(0.3, 1.0)  # half-height of the body
    e1, e2 = rng.uniform(0.3, 1.5, size=2)
    features = list(rng.permutation(FEATURES)[:level])
    top = 2 * c  # where the next piece stacks
    if "hollow" in features:  # a wall of sectors around a hole, with a floor: a cup of the body's footprint
        r = min(a, b)
        wall = rng.uniform(0.08, 0.2) * r
        pieces = ring_pieces(r - wall, r, 0.1 * top, top) + [frustum_piece(r, 0.0, 0.1 * top)]
    else:
        pieces = [_superquadric(a, b, c, e1, e2, 0.0)]
    if "waist" in features:  # a narrow neck, then a second body
        neck_r, neck_h = rng.uniform(0.15, 0.45) * min(a, b), rng.uniform(0.1, 0.3) * top
        pieces.append(frustum_piece(neck_r, top - 0.01, top + neck_h))
        c2 = 0.5 * rng.uniform(0.2, 0.8) * top
        pieces.append(_superquadric(a * rng.uniform(0.5, 1.0), b * rng.uniform(0.5, 1.0), c2, *rng.uniform(0.3, 1.5, 2),
                                    top + neck_h - 0.01))
        top = top + neck_h + 2 * c2
    if "flare" in features:  # a wide frustum at the foot (the body stands on it) or on top
        r0, r1 = rng.uniform(0.3, 0.6) * min(a, b), rng.uniform(0.8, 1.3) * max(a, b)
        h = rng.uniform(0.05, 0.15) * top
        if rng.uniform() < 0.5:  # on top, widening upwards
            pieces.append(frustum_piece(r0, top - 0.01, top + h, r1))
            top += h
        else:  # at the foot, the body standing on its narrow end
            pieces.append(frustum_piece(r1, -h, 0.01, r0))
    if "handle" in features:  # a D-shaped handle off the +x side, as household's mugs
        reach, bar = rng.uniform(0.2, 0.4) * max(a, b), rng.uniform(0.06, 0.12) * max(a, b)
        hi, lo = top * rng.uniform(0.7, 0.85), top * rng.uniform(0.15, 0.35)
        x0, x1, half = a * 0.8, a + reach, bar / 2
        pieces += [box_piece((x0, -half, hi - bar), (x1, half, hi)), box_piece((x0, -half, lo), (x1, half, lo + bar)),
                   box_piece((x1 - bar, -half, lo + bar), (x1, half, hi - bar))]
    if "arm" in features:  # an L (at the foot) or a T (at the top) along -x
        length, thick = rng.uniform(0.3, 0.6), rng.uniform(0.05, 0.15) * top
        z = 0.0 if rng.uniform() < 0.5 else top - thick
        pieces.append(box_piece((-a * 0.8 - length, -b * 0.4, z), (-a * 0.8, b * 0.4, z + thick)))
    if "fin" in features:  # a thin plate along +y
        fin_h, fin_w, t = rng.uniform(0.3, 0.9) * top, rng.uniform(0.15, 0.35), rng.uniform(0.01, 0.03)
        pieces.append(box_piece((-t / 2, b * 0.8, 0.0), (t / 2, b * 0.8 + fin_w, fin_h)))
    if "lump" in features:  # an off-centre block on one side: the shape and its mass become asymmetric
        s = rng.uniform(0.3, 0.6) * min(a, b)
        pieces.append(box_piece((-s / 2, -b - s * 0.8, 0.0), (s / 2, -b * 0.8, s)))
    return pieces
