"""Scale rules (Jacquard-style) and mass properties.

Rules, all configurable in NormalizeConfig:
- Meshes with known units (the ycb, random and shapes sets; a folder declared or given
  `--units m|cm|mm|in`) keep their size; their longest side must lie in [min_size, max_size]
  or the object is rejected as absurd.
- Unitless meshes are rescaled with a sizing profile (SIZING_PROFILES): the longest side
  becomes a size in the profile's range, picked per object from a hash of its id (stable).
  `jacquard` (the default for folders): 8-90 cm, as Jacquard rescaled ShapeNet; many such
  objects are wider than the 10 cm gripper on every side, as in Jacquard. `graspable`:
  8-30 cm with the middle extent capped at 8 cm, so some side always fits the gripper.
- Mass: a known mass wins (published, or declared by the folder). Otherwise Jacquard's size
  rule (80 g at 8 cm, 900 g at 90 cm: 1 kg per metre of longest side), clipped to
  [min_mass, max_mass]; or constant density if mass_rule="density".
- Inertia comes from the mesh volume (the watertight mesh, else its convex hull) scaled to that mass.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import mujoco
import numpy as np

from bench.errors import MeshError
from bench.lazy_import import lazy_import
from bench.objects.units import SIZING_PROFILES, SizingProfile  # noqa: F401  (re-exported)

trimesh = lazy_import("trimesh")  # imported at first use: a prepared object needs none of it


@dataclass(frozen=True)
class NormalizeConfig:
    min_size: float = 0.01
    max_size: float = 1.0
    mass_rule: str = "jacquard"  # "jacquard" | "density"
    mass_per_metre: float = 1.0  # Jacquard: 0.08 kg / 0.08 m == 0.9 kg / 0.9 m
    density: float = 500.0  # kg/m^3, used when mass_rule == "density"
    min_mass: float = 0.01
    max_mass: float = 0.9


@dataclass(frozen=True)
class MassProperties:
    mass: float
    source: str  # "published" | "declared" | "rule" | "density"
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]  # principal moments
    iquat: tuple[float, float, float, float]  # principal axes, wxyz


def _unit_hash(text: str) -> float:
    digest = hashlib.sha256(text.encode()).digest()
    return int.from_bytes(digest[:8], "little") / 2.0**64


def unitless_scale(mesh: trimesh.Trimesh, object_id: str, profile: SizingProfile) -> float:
    """Scale factor for a mesh whose units are unknown."""
    extents = np.sort(mesh.extents)
    lo, hi = profile.longest_side
    target = lo + (hi - lo) * _unit_hash(object_id)
    scale = target / extents[2]
    if profile.max_middle_extent is not None and extents[1] * scale > profile.max_middle_extent:
        scale = profile.max_middle_extent / extents[1]
    return float(scale)


def check_size(mesh: trimesh.Trimesh, path: str, cfg: NormalizeConfig) -> None:
    longest = float(mesh.extents.max())
    if not cfg.min_size <= longest <= cfg.max_size:
        raise MeshError(
            path,
            f"absurd size: longest side {longest:.4g} m is outside [{cfg.min_size}, {cfg.max_size}] m "
            "(wrong units? use a unitless set to rescale)",
        )


def mass_properties(mesh: trimesh.Trimesh, cfg: NormalizeConfig, mass: float | None = None,
                    source: str = "declared") -> MassProperties:
    """`mass` (kg) with its `source` when known; else the configured rule."""
    solid = mesh if mesh.is_watertight and mesh.volume > 0 else mesh.convex_hull
    volume = float(solid.volume)
    if mass is None:  # a known mass wins over the rule
        source = "rule" if cfg.mass_rule == "jacquard" else cfg.mass_rule
        if cfg.mass_rule == "jacquard":
            mass = cfg.mass_per_metre * float(mesh.extents.max())
        elif cfg.mass_rule == "density":
            mass = cfg.density * volume
        else:
            raise ValueError(f"unknown mass_rule {cfg.mass_rule!r}")
        mass = float(np.clip(mass, cfg.min_mass, cfg.max_mass))
    tensor = np.asarray(solid.moment_inertia, dtype=float) * (mass / (solid.density * volume))
    moments, axes = np.linalg.eigh(tensor)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    # Thin shells can give a near-zero moment: keep MuJoCo's triangle inequality satisfied.
    moments = np.maximum(moments, 1e-3 * moments.max())
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, axes.flatten())
    return MassProperties(
        mass=mass,
        source=source,
        com=tuple(float(c) for c in solid.center_mass),
        inertia=tuple(float(m) for m in moments),
        iquat=tuple(float(q) for q in quat),
    )
