"""The procedural `household` set: seeded, the shapes its docstring promises, sized by a
profile, and run end to end from the command line on a fresh cache."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bench.errors import BenchError, MeshError
from bench.objects.asset import build_object
from bench.objects.household import KINDS, PER_KIND, household_ids, household_pieces
from bench.objects.sets import ObjectSpec, find_object, resolve_set


def test_the_set_has_every_kind_and_the_same_objects_every_time():
    ids = household_ids()
    assert len(ids) == len(set(ids)) == len(KINDS) * PER_KIND
    for oid in ("mug_003", "tool_017"):
        a, b = household_pieces(oid), household_pieces(oid)
        assert all(np.array_equal(p.vertices, q.vertices) for p, q in zip(a, b))
    assert not np.allclose(household_pieces("box_000")[0].extents, household_pieces("box_001")[0].extents)


@pytest.mark.parametrize("kind", KINDS)
def test_every_piece_is_a_closed_convex_hull(kind):
    for i in range(3):
        for piece in household_pieces(f"{kind}_{i:03d}"):
            assert piece.is_watertight and piece.is_convex and piece.volume > 0


def _radius_at(pieces, z: float) -> float:
    """The object's widest horizontal reach (from the z axis) among vertices near height z."""
    pts = np.concatenate([p.vertices for p in pieces])
    near = np.abs(pts[:, 2] - z) < 0.02
    return float(np.hypot(pts[near, 0], pts[near, 1]).max())


def test_shapes_are_what_their_names_say():
    for i in range(5):
        bottle = household_pieces(f"bottle_{i:03d}")
        assert _radius_at(bottle, 1.0) < 0.5 * _radius_at(bottle, 0.0)  # a neck narrower than the body
        mug = household_pieces(f"mug_{i:03d}")
        pts = np.concatenate([p.vertices for p in mug])
        assert pts[:, 0].max() > -pts[:, 0].min() * 1.2  # a handle on one side
        bowl = household_pieces(f"bowl_{i:03d}")
        top = max(p.vertices[:, 2].max() for p in bowl)
        assert _radius_at(bowl, top) > 1.5 * _radius_at(bowl, 0.0)  # a rim wider than the foot
        tool = household_pieces(f"tool_{i:03d}")
        ext = np.sort(np.ptp(np.concatenate([p.vertices for p in tool]), axis=0))
        assert ext[2] > 2.5 * ext[1]  # long


def test_objects_are_sized_by_the_jacquard_rule_or_the_profile_asked_for():
    for units, (lo, hi) in (("jacquard", (0.08, 0.90)), ("graspable", (0.08, 0.30))):
        specs = resolve_set("household", None if units == "jacquard" else units)
        for spec in specs[::37]:
            obj = build_object(spec)
            assert lo - 1e-6 <= obj.extents.max() <= hi + 1e-6
            assert obj.decomposition == "pieces" and len(obj.hulls) == len(household_pieces(spec.id))
            assert obj.mass.source == "rule"
    with pytest.raises(BenchError, match="sizing profile"):
        resolve_set("household", "cm")


def test_an_unknown_household_object_is_one_clear_error():
    with pytest.raises(MeshError, match="unknown household object"):
        build_object(ObjectSpec("household", "teapot_000", "household:teapot_000", units="jacquard"))
    with pytest.raises(BenchError, match="no object"):
        find_object(resolve_set("household"), "teapot_000")


def test_a_benchmark_run_on_household_objects_from_the_command_line(tmp_path, monkeypatch):
    from bench.cli import main

    monkeypatch.setenv("GRASPBENCH_CACHE", str(tmp_path / "fresh-cache"))
    out = tmp_path / "run"
    assert main(["run", "--policy", "centroid", "--objects", "household", "--units", "graspable", "--limit", "2",
                 "--poses", "1", "--robot", "floating", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] + len(summary.get("unsettled_scenes", [])) == 2
    assert summary["config"]["objects"] == "household" and summary["config"]["units"] == "graspable"
