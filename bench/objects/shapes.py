"""Small procedural shapes: a fast, dependency-free object set for tests and smoke runs."""

from __future__ import annotations

from collections.abc import Callable

from bench.lazy_import import lazy_import

trimesh = lazy_import("trimesh")  # imported at first use: a prepared object needs none of it


def _box(x: float, y: float, z: float) -> Callable[[], trimesh.Trimesh]:
    return lambda: trimesh.creation.box(extents=(x, y, z))


def _cylinder(radius: float, height: float) -> Callable[[], trimesh.Trimesh]:
    return lambda: trimesh.creation.cylinder(radius=radius, height=height, sections=32)


# Sizes in metres.
SHAPES: dict[str, Callable[[], trimesh.Trimesh]] = {
    "box_4x6x14": _box(0.04, 0.06, 0.14),
    "cube_5": _box(0.05, 0.05, 0.05),
    "wide_box_14x14x5": _box(0.14, 0.14, 0.05),
    "long_bar_30": _box(0.30, 0.03, 0.03),
    "cylinder_r3_h12": _cylinder(0.03, 0.12),
    "disc_r4_h2": _cylinder(0.04, 0.02),
    "heavy_bar_40": _box(0.40, 0.035, 0.03),
}

# Masses that override the size rule: the heavy bar is where holding it matters.
SHAPE_MASSES: dict[str, float] = {"heavy_bar_40": 1.5}
