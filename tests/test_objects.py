import numpy as np
import pytest
import trimesh

from bench.errors import MeshError
from bench.objects.asset import build_object
from bench.objects.decompose import DecompConfig
from bench.objects.mesh_io import load_mesh
from bench.objects.sets import ObjectSpec, find_object, resolve_set


def test_ycb_set_has_78_objects_with_shipped_decompositions():
    specs = resolve_set("ycb")
    assert len(specs) == 78
    mug = build_object(find_object(specs, "025_mug"))
    assert mug.decomposition_source == "shipped" and mug.decomposition == "coacd"
    assert len(mug.hulls) > 1  # the handle is not filled in
    assert 0.08 < mug.extents.max() < 0.15  # real scale kept (metres)
    assert mug.mass.mass == pytest.approx(0.118) and mug.mass.source == "published"  # YCB's table


def test_ycb_uses_published_masses_and_the_rule_only_where_none_is_published():
    specs = resolve_set("ycb")
    masses = {s.id: s.mass for s in specs}
    # the figures the fidelity issue quotes from the YCB table
    assert masses["021_bleach_cleanser"] == pytest.approx(1.131)
    assert masses["035_power_drill"] == pytest.approx(0.895)
    assert masses["033_spatula"] == pytest.approx(0.0515)
    marbles = build_object(find_object(specs, "063-a_marbles"))  # no per-piece mass published
    assert marbles.mass.source == "rule" and marbles.mass.mass == pytest.approx(max(0.01, marbles.extents.max()))


def test_random_set_uses_the_files_convex_pieces():
    specs = resolve_set("random")
    assert len(specs) == 1000
    obj = build_object(find_object(specs, "000"))
    assert obj.decomposition == "pieces" and len(obj.hulls) == 5
    assert 0.05 < obj.extents.max() < 0.2  # scaled 0.015 as the URDF says
    assert all(m > 0 for m in obj.mass.inertia)  # not the URDF's izz=0


def test_random_168_is_rejected_with_a_clear_message():
    with pytest.raises(MeshError, match=r"168\.obj: .*NaN"):
        build_object(find_object(resolve_set("random"), "168"))


def _write_meshes(root):
    box = trimesh.creation.box(extents=(2.0, 1.0, 0.5))  # unitless, ShapeNet-like
    shapenet = root / "02876657" / "abc123" / "models"
    shapenet.mkdir(parents=True)
    box.export(shapenet / "model_normalized.obj")
    trimesh.creation.cylinder(radius=1.0, height=3.0).export(root / "can.stl")
    trimesh.creation.icosphere().export(root / "ball.ply")
    trimesh.creation.box(extents=(1, 2, 3)).export(root / "brick.glb")


@pytest.mark.parametrize("profile", ["jacquard", "graspable"])
def test_a_directory_of_meshes_is_rescaled_with_a_sizing_profile(tmp_path, profile):
    from bench.objects.normalize import SIZING_PROFILES

    _write_meshes(tmp_path)
    specs = resolve_set(str(tmp_path), units=profile if profile != "jacquard" else None)  # jacquard: the default
    assert [s.id for s in specs] == ["02876657/abc123/models/model_normalized.obj", "ball.ply", "brick.glb", "can.stl"]
    prof = SIZING_PROFILES[profile]
    for s in specs:
        obj = build_object(s)
        ext = np.sort(obj.extents)
        assert ext[2] <= prof.longest_side[1] + 1e-9
        if prof.max_middle_extent is None:
            assert ext[2] >= prof.longest_side[0] - 1e-9
        else:
            assert ext[1] <= prof.max_middle_extent + 1e-9  # a 10 cm gripper can close across it
    again = build_object(specs[0])
    assert again.scale == build_object(specs[0]).scale  # the size picked per id is stable


def test_units_keep_a_folder_mesh_at_its_size_and_a_declaration_sets_units_and_masses(tmp_path):
    trimesh.creation.box(extents=(40.0, 60.0, 140.0)).export(tmp_path / "box_mm.stl")
    box = build_object(resolve_set(str(tmp_path), units="mm")[0])
    assert np.sort(box.extents) == pytest.approx([0.04, 0.06, 0.14])
    (tmp_path / "graspbench.toml").write_text('units = "mm"\n[mass_kg]\n"box_mm.stl" = 0.5\n')
    declared = build_object(resolve_set(str(tmp_path))[0])
    assert np.sort(declared.extents) == pytest.approx([0.04, 0.06, 0.14])
    assert declared.mass.mass == pytest.approx(0.5) and declared.mass.source == "declared"


@pytest.mark.parametrize("text, problem", [('units = "furlong"\n', "unknown units"),
                                           ('[mass_kg]\n"nothere.stl" = 1.0\n', "not in the folder"),
                                           ('[mass_kg]\n"box.stl" = -1\n', "positive"),
                                           ("units = \n", "not valid TOML")])
def test_a_bad_declaration_is_one_line_naming_the_file(tmp_path, text, problem):
    from bench.errors import BenchError

    trimesh.creation.box(extents=(0.04, 0.06, 0.14)).export(tmp_path / "box.stl")
    (tmp_path / "graspbench.toml").write_text(text)
    with pytest.raises(BenchError, match=problem) as err:
        resolve_set(str(tmp_path))
    assert "graspbench.toml" in str(err.value) and "\n" not in str(err.value)


def test_repairs_are_recorded(tmp_path):
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    soup = trimesh.Trimesh(box.vertices[box.faces].reshape(-1, 3), np.arange(36).reshape(-1, 3), process=False)
    path = tmp_path / "soup.stl"
    soup.export(path)
    loaded = load_mesh(str(path))
    assert any("merged" in r for r in loaded.repairs)
    assert loaded.mesh.is_watertight


@pytest.fixture
def bad_dir(tmp_path):
    (tmp_path / "empty.ply").write_text("")
    (tmp_path / "notes.txt").write_text("v 0 0 0\n")
    (tmp_path / "text.stl").write_text("hello, not a mesh\n")
    (tmp_path / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage" * 10)
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    grid = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    grid.vertices[:, 2] = 0.0  # flattened: zero volume
    trimesh.Trimesh(grid.vertices, grid.faces, process=False).export(tmp_path / "flat.obj")
    trimesh.creation.box(extents=(50, 50, 50)).export(tmp_path / "huge.stl")
    trimesh.creation.box(extents=(0.05, 0.04, 0.03)).export(tmp_path / "good.stl")
    return tmp_path


@pytest.mark.parametrize("name, problem", [
    ("empty.ply", "empty file"),
    ("text.stl", "no triangles could be read"),
    ("broken.glb", "unreadable mesh"),
    ("nan.obj", "NaN or infinite"),
    ("flat.obj", "zero volume"),
    ("huge.stl", "absurd size"),
    ("missing.obj", "file not found"),
    ("notes.txt", "unsupported mesh format"),
])
def test_each_kind_of_bad_mesh_gives_a_one_line_error(bad_dir, name, problem):
    spec = ObjectSpec("dir", name, str(bad_dir / name))  # metric: the huge box is not rescaled
    with pytest.raises(MeshError) as info:
        build_object(spec)
    message = str(info.value)
    assert str(bad_dir / name) in message and problem in message and "\n" not in message


def test_coacd_timeout_falls_back_to_the_convex_hull_and_says_so(tmp_path):
    mesh = trimesh.creation.annulus(r_min=0.02, r_max=0.04, height=0.02)
    path = tmp_path / "ring.stl"
    mesh.export(path)
    obj = build_object(ObjectSpec("dir", "ring.stl", str(path)), dcfg=DecompConfig(timeout_s=0.01), shipped=None)
    assert obj.decomposition == "convex_hull_fallback" and "timed out" in obj.note
    assert len(obj.hulls) == 1


def test_decomposition_cache_is_hit_the_second_time(tmp_path):
    a = trimesh.creation.box(extents=(0.1, 0.02, 0.02))
    b = trimesh.creation.box(extents=(0.02, 0.1, 0.02))
    b.apply_translation((0.04, 0.04, 0))
    path = tmp_path / "ell.stl"
    trimesh.util.concatenate([a, b]).export(path)
    spec = ObjectSpec("dir", "ell.stl", str(path))
    first = build_object(spec, shipped=None)
    second = build_object(spec, shipped=None)
    assert first.decomposition_source == "computed" and second.decomposition_source == "cache"
    assert len(first.hulls) == len(second.hulls) >= 2
    for h1, h2 in zip(first.hulls, second.hulls):
        np.testing.assert_allclose(h1, h2, atol=1e-6)
    changed = build_object(spec, dcfg=DecompConfig(threshold=0.2), shipped=None)
    assert changed.decomposition_source == "computed"  # parameters are part of the key


def test_a_textured_obj_loads(tmp_path):
    import cv2

    box = trimesh.creation.box(extents=(0.05, 0.06, 0.07))
    lines = ["mtllib box.mtl", "usemtl skin"] + [f"v {x} {y} {z}" for x, y, z in box.vertices]
    lines += [f"vt {u} {v}" for u, v in np.random.default_rng(0).random((len(box.vertices), 2))]
    lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in box.faces]
    (tmp_path / "box.obj").write_text("\n".join(lines) + "\n")
    (tmp_path / "box.mtl").write_text("newmtl skin\nmap_Kd skin.png\n")
    cv2.imwrite(str(tmp_path / "skin.png"), np.full((8, 8, 3), 128, np.uint8))
    obj = build_object(ObjectSpec("dir", "box.obj", str(tmp_path / "box.obj")))
    np.testing.assert_allclose(np.sort(obj.extents), [0.05, 0.06, 0.07], atol=1e-9)


def test_a_prepared_object_is_read_back_exactly_and_needs_no_trimesh(tmp_path, monkeypatch):
    import json
    import subprocess
    import sys

    monkeypatch.setenv("GRASPBENCH_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "ell.stl"
    parts = [trimesh.creation.box(extents=(0.1, 0.02, 0.02)), trimesh.creation.box(extents=(0.02, 0.1, 0.02))]
    parts[1].apply_translation((0.04, 0.04, 0))
    trimesh.util.concatenate(parts).export(path)
    spec = ObjectSpec("dir", "ell.stl", str(path))
    monkeypatch.setenv("GRASPBENCH_PREPARED_CACHE", "off")
    reference = build_object(spec, shipped=None)
    monkeypatch.delenv("GRASPBENCH_PREPARED_CACHE")
    missed, hit = build_object(spec, shipped=None), build_object(spec, shipped=None)
    assert list((tmp_path / "cache" / "prepared").rglob("*.npz"))
    for obj in (missed, hit):
        assert np.array_equal(obj.mesh.vertices, reference.mesh.vertices)
        assert np.array_equal(obj.mesh.faces, reference.mesh.faces)
        assert obj.mass == reference.mass and obj.scale == reference.scale and obj.repairs == reference.repairs
        assert np.array_equal(obj.extents, reference.mesh.to_trimesh().extents)
    # another process meeting it again never imports trimesh (nor scipy.spatial or networkx with it)
    code = ("import sys; from bench.objects.asset import build_object; from bench.objects.sets import ObjectSpec; "
            f"o = build_object(ObjectSpec('dir', 'ell.stl', {str(path)!r}), shipped=None); "
            "print(json.dumps([o.mass.mass, 'trimesh.base' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", "import json; " + code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == [reference.mass.mass, False]
    # the file's bytes are in the key: an edited mesh is prepared again, not read stale
    trimesh.creation.box(extents=(0.05, 0.05, 0.05)).export(path)
    np.testing.assert_allclose(build_object(spec, shipped=None).extents, [0.05, 0.05, 0.05], atol=1e-9)
