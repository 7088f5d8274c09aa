"""Property-based: whatever broken file the loader is given (random bytes under a mesh
extension, OBJ text with NaN / infinite / huge coordinates, out-of-range or degenerate faces),
build_object either makes an object or raises MeshError: one line naming the file. Never
another exception from deep inside trimesh, numpy or CoACD."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from bench.errors import MeshError  # noqa: E402
from bench.objects.asset import SimObject, build_object  # noqa: E402
from bench.objects.decompose import DecompConfig  # noqa: E402
from bench.objects.sets import ObjectSpec  # noqa: E402

# A valid random mesh would be decomposed: keep CoACD small and bounded.
QUICK = DecompConfig(preprocess_resolution=20, resolution=200, mcts_iterations=10, timeout_s=5.0)
_names = itertools.count()

coordinate = st.one_of(st.floats(-0.2, 0.2), st.floats(allow_nan=True, allow_infinity=True, width=32),
                       st.sampled_from([1e9, -1e9, 0.0]))
vertex = st.tuples(coordinate, coordinate, coordinate)
face = st.tuples(*[st.integers(-3, 14)] * 3)


def _obj_text(vertices: list, faces: list) -> str:
    lines = [f"v {x} {y} {z}" for x, y, z in vertices] + [f"f {a} {b} {c}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


def _check(path: Path) -> None:
    spec = ObjectSpec("dir", path.name, str(path))
    try:
        obj = build_object(spec, dcfg=QUICK, shipped=None)
    except MeshError as exc:
        message = str(exc)
        assert str(path) in message, message
        assert "\n" not in message, message
        return
    assert isinstance(obj, SimObject) and obj.mass.mass > 0 and obj.hulls


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=3000), ext=st.sampled_from(["obj", "stl", "ply", "glb", "off"]))
def test_random_bytes_under_a_mesh_name_give_one_line_errors(tmp_path: Path, data: bytes, ext: str) -> None:
    path = tmp_path / f"bytes{next(_names)}.{ext}"
    path.write_bytes(data)
    _check(path)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(vertices=st.lists(vertex, max_size=12), faces=st.lists(face, max_size=20))
def test_broken_obj_geometry_gives_one_line_errors(tmp_path: Path, vertices: list, faces: list) -> None:
    path = tmp_path / f"mesh{next(_names)}.obj"
    path.write_text(_obj_text(vertices, faces))
    _check(path)


def _box() -> tuple[list, list]:
    import trimesh

    b = trimesh.creation.box(extents=(0.06, 0.04, 0.1))
    return [tuple(v) for v in b.vertices.tolist()], [tuple(int(i) + 1 for i in f) for f in b.faces]


MUTATIONS = ("none", "nan_vertex", "inf_vertex", "drop_faces", "bad_index", "flatten", "huge", "tiny", "duplicate")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mutation=st.sampled_from(MUTATIONS), which=st.integers(0, 7), keep=st.integers(0, 11))
def test_a_broken_copy_of_a_good_box_fails_cleanly_and_the_good_one_loads(tmp_path: Path, mutation: str,
                                                                          which: int, keep: int) -> None:
    vertices, faces = _box()
    x, y, z = vertices[which]
    if mutation == "nan_vertex":
        vertices[which] = (float("nan"), y, z)
    elif mutation == "inf_vertex":
        vertices[which] = (x, float("inf"), z)
    elif mutation == "drop_faces":
        faces = faces[:keep]
    elif mutation == "bad_index":
        faces[keep] = (faces[keep][0], 99, faces[keep][2])
    elif mutation == "flatten":
        vertices = [(vx, vy, 0.0) for vx, vy, _ in vertices]
    elif mutation in ("huge", "tiny"):
        s = 1e3 if mutation == "huge" else 1e-4
        vertices = [(vx * s, vy * s, vz * s) for vx, vy, vz in vertices]
    elif mutation == "duplicate":
        faces = faces + faces
    path = tmp_path / f"box{next(_names)}.obj"
    path.write_text(_obj_text(vertices, faces))
    if mutation == "none":
        assert isinstance(build_object(ObjectSpec("dir", path.name, str(path)), dcfg=QUICK, shipped=None), SimObject)
    elif mutation in ("nan_vertex", "inf_vertex", "flatten", "huge", "tiny"):
        with pytest.raises(MeshError):  # each of these can never be a benchmark object
            build_object(ObjectSpec("dir", path.name, str(path)), dcfg=QUICK, shipped=None)
    _check(path)
