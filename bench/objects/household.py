"""The `household` object set: seeded procedural boxes, cans, bottles with necks, mugs with
handles, bowls and long-handled tools, for training data that is never YCB.

Each object is built from convex pieces laid edge to edge (a mug is wall sectors, a floor and
a handle of short segments), so its collision hulls are exact and it needs neither a boolean
library nor CoACD; its rendered mesh is the pieces together. Proportions are drawn from the
object's id (`<kind>_<index>`, sha256-seeded); the size follows Jacquard's rule like any
unitless mesh (`jacquard` sizing: the longest side 8-90 cm, picked from the id) and the mass
Jacquard's size rule (bench.objects.normalize). The proportions, as fractions of the object's
longest dimension before sizing (docs/objects.md, lists them too):

- box: the two shorter sides 0.15-1 each;
- can: height over diameter 0.4-3 (a flat tin to a tall can);
- bottle: body diameter 0.25-0.45 of the height, body 50-70% of the height, a shoulder 10-20%,
  a neck 0.25-0.45 of the body's diameter;
- mug: height over diameter 0.8-1.5, wall 5-10% of the diameter, floor 8% of the height, a
  D-shaped handle reaching 25-45% of the diameter out, its bar 8-12% of the diameter;
- bowl: height over rim diameter 0.25-0.5, foot diameter 35-55% of the rim's, wall 4-8% of the rim;
- tool: a handle 5-10% of the length thick (round or flat) and a head 8-35% of the length wide:
  a hammer's block 1.5 handle thicknesses long, or a spatula's blade or a brush's block (half as
  wide) over the last 30-55% of the length.
"""

from __future__ import annotations

import hashlib

import numpy as np

from bench.lazy_import import lazy_import
from bench.objects.pieces import box_piece, convex_piece, frustum_piece, ring_pieces

trimesh = lazy_import("trimesh")  # imported at first use: a prepared object needs none of it

KINDS = ("box", "can", "bottle", "mug", "bowl", "tool")
PER_KIND = 50  # objects of each kind in the set


def household_ids() -> list[str]:
    return [f"{kind}_{i:03d}" for kind in KINDS for i in range(PER_KIND)]


def household_pieces(object_id: str) -> list[trimesh.Trimesh]:
    """The object's convex pieces, z up, in units of its longest dimension (about 1).
    Raises KeyError for an id that is not `<kind>_<index>` of a known kind."""
    kind = object_id.rsplit("_", 1)[0]
    if kind not in _BUILDERS:
        raise KeyError(object_id)
    digest = hashlib.sha256(f"household|{object_id}".encode()).digest()
    rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
    return _BUILDERS[kind](rng)


def _box(rng: np.random.Generator) -> list[trimesh.Trimesh]:
    b, c = rng.uniform(0.15, 1.0, size=2)
    return [box_piece((-0.5, -b / 2, 0), (0.5, b / 2, c))]


def _can(rng: np.random.Generator) -> list[trimesh.Trimesh]:
    aspect = rng.uniform(0.4, 3.0)  # height / diameter
    d = 1.0 / max(aspect, 1.0)
    return [frustum_piece(d / 2, 0.0, d * aspect)]


def _bottle(rng: np.random.Generator) -> list[trimesh.Trimesh]:
    h = 1.0
    r = rng.uniform(0.25, 0.45) * h / 2
    body, shoulder = rng.uniform(0.5, 0.7) * h, rng.uniform(0.1, 0.2) * h
    neck_r = rng.uniform(0.25, 0.45) * r
    return [frustum_piece(r, 0.0, body), frustum_piece(r, body, body + shoulder, neck_r), frustum_piece(neck_r, body + shoulder, h)]


def _mug(rng: np.random.Generator) -> list[trimesh.Trimesh]:
    aspect = rng.uniform(0.8, 1.5)  # height / diameter
    d = 1.0 / max(aspect, 1.0)
    h, wall = d * aspect, rng.uniform(0.05, 0.10) * d
    floor = 0.08 * h
    pieces = ring_pieces(d / 2 - wall, d / 2, floor, h) + [frustum_piece(d / 2, 0.0, floor)]
    # A D-shaped handle in the xz plane: a bar out from the wall, down, and back.
    reach, bar = rng.uniform(0.25, 0.45) * d, rng.uniform(0.08, 0.12) * d
    top, bottom = h * rng.uniform(0.75, 0.85), h * rng.uniform(0.2, 0.35)
    x0, x1 = d / 2 - wall / 2, d / 2 + reach
    half = bar / 2
    pieces.append(box_piece((x0, -half, top - bar), (x1, half, top)))  # upper arm
    pieces.append(box_piece((x0, -half, bottom), (x1, half, bottom + bar)))  # lower arm
    pieces.append(box_piece((x1 - bar, -half, bottom + bar), (x1, half, top - bar)))  # the grip
    return pieces


def _bowl(rng: np.random.Generator) -> list[trimesh.Trimesh]:
    d = 1.0
    h = rng.uniform(0.25, 0.5) * d
    foot, wall = rng.uniform(0.35, 0.55) * d / 2, rng.uniform(0.04, 0.08) * d
    floor = max(wall, 0.05 * h)
    # Two bands: the wall flares from the foot to the rim, steeper near the rim.
    mid_z, mid_r = 0.5 * h, foot + 0.7 * (d / 2 - foot)
    pieces = [frustum_piece(foot, 0.0, floor)]
    pieces += ring_pieces(foot - wall, foot, floor, mid_z, mid_r - wall, mid_r)
    pieces += ring_pieces(mid_r - wall, mid_r, mid_z, h, d / 2 - wall, d / 2)
    return pieces


def _tool(rng: np.random.Generator) -> list[trimesh.Trimesh]:
    length = 1.0
    thick = rng.uniform(0.05, 0.10) * length
    head_kind = int(rng.integers(3))  # a hammer's block, a spatula's blade or a brush's block
    width = rng.uniform(0.08, 0.35) * length
    # Along the handle: a hammer's block is short (1.5 handle thicknesses); blades and brushes are long.
    handle = length - 1.5 * thick if head_kind == 0 else rng.uniform(0.45, 0.7) * length
    if rng.uniform() < 0.5:  # a round handle
        grip = frustum_piece(thick / 2, 0.0, handle)
        grip.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        grip.apply_translation([0, 0, thick / 2])
    else:  # a flat one
        grip = box_piece((0, -thick / 2, 0), (handle, thick / 2, thick * 0.6))
    overlap = 0.02 * length  # the head's socket around the handle's end
    if head_kind == 0:
        head = box_piece((handle - overlap, -width / 2, 0), (length, width / 2, 1.5 * thick))
    elif head_kind == 1:
        head = box_piece((handle - overlap, -width / 2, 0), (length, width / 2, 0.25 * thick))
    else:
        head = box_piece((handle - overlap, -width / 4, 0), (length, width / 4, 1.2 * thick))
    return [grip, head]


_BUILDERS = {"box": _box, "can": _can, "bottle": _bottle, "mug": _mug, "bowl": _bowl, "tool": _tool}
