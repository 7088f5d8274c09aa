"""Turn an ObjectSpec into a simulation-ready object: mesh, hulls, mass properties."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bench.errors import MeshError
from bench.lazy_import import lazy_import
from bench.objects.decompose import DecompConfig, Decomposition, decompose
from bench.objects.graded_family import graded_pieces
from bench.objects.household import KINDS as HOUSEHOLD_KINDS
from bench.objects.household import household_pieces
from bench.objects.mesh_arrays import MeshArrays
from bench.objects.mesh_cache import load_mesh_cached
from bench.objects.normalize import (
    SIZING_PROFILES,
    MassProperties,
    NormalizeConfig,
    check_size,
    mass_properties,
    unitless_scale,
)
from bench.objects.prepared import PreparedObject, prepared_object
from bench.objects.sets import ObjectSpec
from bench.objects.shapes import SHAPES

trimesh = lazy_import("trimesh")  # only the cold path (an object not prepared before) needs it

# Decompositions of the default set, produced by `make assets` (bench assets).
SHIPPED_DECOMPOSITIONS = Path(__file__).resolve().parents[2] / "assets" / "decompositions"


@dataclass
class SimObject:
    spec: ObjectSpec
    mesh: MeshArrays  # visual mesh, metres, bounding-box centre at the origin
    hulls: list[np.ndarray]  # collision hull vertices in the same frame
    mass: MassProperties
    scale: float
    decomposition: str  # how the hulls were made
    decomposition_source: str  # "shipped" | "cache" | "computed" | "file"
    repairs: list[str] = field(default_factory=list)
    note: str = ""

    @property
    def extents(self) -> np.ndarray:
        return np.asarray(self.mesh.extents)

    @property
    def rgba(self) -> tuple[float, float, float, float]:
        """A stable colour per object id, saturated enough to stand out from the table."""
        h = hashlib.sha256(self.spec.id.encode()).digest()
        hue = h[0] / 255.0
        r, g, b = (0.5 + 0.45 * np.cos(2 * np.pi * (hue + k / 3.0)) for k in range(3))
        return (float(r), float(g), float(b), 1.0)

    def summary(self) -> dict:
        return {
            "id": self.spec.id,
            "size_m": [round(float(e), 4) for e in self.extents],
            "mass_kg": round(self.mass.mass, 4),
            "mass_source": self.mass.source,
            "units": self.spec.units,
            "hulls": len(self.hulls),
            "decomposition": self.decomposition,
            "repairs": self.repairs,
        }


def _load(spec: ObjectSpec):
    if spec.source.startswith("shape:"):
        name = spec.source.split(":", 1)[1]
        if name not in SHAPES:
            raise MeshError(spec.source, "unknown procedural shape")
        mesh = SHAPES[name]()
        return mesh, None, []
    if spec.source.startswith("household:"):
        try:
            pieces = household_pieces(spec.source.split(":", 1)[1])
        except KeyError:
            raise MeshError(spec.source, "unknown household object (kinds: " + ", ".join(HOUSEHOLD_KINDS) + ")") from None
        return trimesh.util.concatenate(pieces), pieces, []
    if spec.source.startswith("graded:"):
        try:
            pieces = graded_pieces(spec.source.split(":", 1)[1])
        except KeyError:
            raise MeshError(spec.source, "not an id of the graded family (graded_<level 0-6>_<index 0-99>)") from None
        for k, piece in enumerate(pieces):  # a generator fault is the object's error, not a bad hull in MuJoCo
            if not piece.is_watertight or piece.volume <= 0:
                raise MeshError(spec.source, f"the generator made piece {k} non-watertight or flat")
        return trimesh.util.concatenate(pieces), pieces, []
    loaded = load_mesh_cached(spec.source, scale=spec.scale, split_pieces=spec.convex_pieces)
    return loaded.mesh, loaded.pieces, loaded.repairs


def prepare_mesh(spec: ObjectSpec, ncfg: NormalizeConfig):
    """Load, validate and normalise: (mesh, convex pieces or None, repairs, scale)."""
    mesh, pieces, repairs = _load(spec)
    scale = spec.scale
    if spec.sizing is not None:
        s = unitless_scale(mesh, spec.id, SIZING_PROFILES[spec.sizing])
        mesh.apply_scale(s)
        pieces = [p.apply_scale(s) for p in pieces] if pieces else pieces
        scale *= s
    check_size(mesh, spec.source, ncfg)
    centre = mesh.bounds.mean(axis=0)
    mesh.apply_translation(-centre)
    if pieces:
        pieces = [p.apply_translation(-centre) for p in pieces]
    return mesh, pieces, repairs, scale


def _prepare(spec: ObjectSpec, ncfg: NormalizeConfig) -> PreparedObject:
    """Load, validate, normalise and weigh (trimesh's part of build_object)."""
    try:
        mesh, pieces, repairs, scale = prepare_mesh(spec, ncfg)
    except MeshError:
        raise
    except Exception as exc:  # a mesh that breaks a library: still one line naming the file
        raise MeshError(spec.source, f"cannot process mesh ({type(exc).__name__}: {exc})".splitlines()[0]) from None
    try:
        mass = mass_properties(mesh, ncfg, spec.mass, spec.mass_source or "declared")
    except Exception as exc:
        raise MeshError(spec.source, f"cannot compute mass properties ({exc})") from None
    piece_vertices = [np.asarray(p.vertices) for p in pieces] if pieces else None
    return PreparedObject(MeshArrays.of(mesh), piece_vertices, repairs, scale, mass)


def build_object(
    spec: ObjectSpec,
    ncfg: NormalizeConfig | None = None,
    dcfg: DecompConfig | None = None,
    shipped: Path | None = SHIPPED_DECOMPOSITIONS,
) -> SimObject:
    """Load, validate, normalise and decompose one object. Raises MeshError on bad input."""
    ncfg = ncfg or NormalizeConfig()
    dcfg = dcfg or DecompConfig()
    prepared = prepared_object(spec, ncfg, _prepare)
    if prepared.piece_vertices:
        dec, source = Decomposition(hulls=list(prepared.piece_vertices), method="pieces"), "file"
    else:
        dec, source = decompose(prepared.mesh, dcfg, shipped, label=spec.source)
    return SimObject(
        spec=spec, mesh=prepared.mesh, hulls=dec.hulls, mass=prepared.mass, scale=prepared.scale,
        decomposition=dec.method, decomposition_source=source, repairs=prepared.repairs, note=dec.note,
    )
