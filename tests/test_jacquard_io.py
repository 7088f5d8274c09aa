"""Jacquard and Cornell readers on tiny synthetic folders, and the angle conventions."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from bench.data.cornell import iter_cornell, read_cpos
from bench.data.jacquard import iter_jacquard, read_grasps_txt, write_grasps_txt
from bench.errors import BenchError
from bench.grasp import Rectangle, normalize_theta

H, W = 24, 32


def _write_image(folder: Path, stem: str, rects: list[Rectangle], seed: int,
                 with_mask: bool = True) -> dict:
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    rgb[0, 0] = (255, 0, 0)  # pure red in RGB order
    depth = rng.uniform(0.4, 0.9, (H, W)).astype(np.float32)
    mask = np.zeros((H, W), bool)
    mask[5:15, 8:20] = True
    folder.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(folder / f"{stem}_RGB.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    assert cv2.imwrite(str(folder / f"{stem}_perfect_depth.tiff"), depth)
    if with_mask:
        assert cv2.imwrite(str(folder / f"{stem}_mask.png"), mask.astype(np.uint8) * 255)
    write_grasps_txt(folder / f"{stem}_grasps.txt", rects)
    return {"rgb": rgb, "depth": depth, "mask": mask if with_mask else None, "grasps": rects}


@pytest.fixture
def jacquard_root(tmp_path: Path) -> tuple[Path, dict]:
    truth = {}
    a = [Rectangle(10.123, 12.5, 30.0, 15.0, 4.0), Rectangle(20.0, 8.25, -61.337, 9.5, 3.0)]
    b = [Rectangle(16.0, 12.0, 90.0, 12.0, 5.0)]
    c = [Rectangle(5.5, 6.5, -0.01, 7.0, 2.0), Rectangle(30.0, 2.0, 45.0, 3.0, 1.0)]
    truth["0_objA"] = _write_image(tmp_path / "objA", "0_objA", a, 0)
    truth["1_objA"] = _write_image(tmp_path / "objA", "1_objA", b, 1, with_mask=False)
    # the official archives nest objects one level deeper
    truth["10_objB"] = _write_image(tmp_path / "Jacquard_Dataset_0" / "objB", "10_objB", c, 2)
    truth["2_objB"] = _write_image(tmp_path / "Jacquard_Dataset_0" / "objB", "2_objB", c[:1], 3)
    return tmp_path, truth


def test_iter_jacquard_reads_back_what_was_written(jacquard_root):
    root, truth = jacquard_root
    samples = list(iter_jacquard(root))
    # objects sorted, images in numeric (not string) order of k
    assert [s.image_id for s in samples] == ["0_objA", "1_objA", "2_objB", "10_objB"]
    for s in samples:
        t = truth[s.image_id]
        assert s.source == "jacquard" and s.object_id == s.image_id.split("_", 1)[1]
        assert s.rgb.dtype == np.uint8 and s.rgb.shape == (H, W, 3)
        np.testing.assert_array_equal(s.rgb, t["rgb"])
        assert tuple(s.rgb[0, 0]) == (255, 0, 0)  # BGR was turned into RGB
        assert s.depth.dtype == np.float32 and s.depth.shape == (H, W)
        np.testing.assert_array_equal(s.depth, t["depth"])  # metres, bit exact
        if t["mask"] is None:
            assert s.mask is None
        else:
            assert s.mask.dtype == bool
            np.testing.assert_array_equal(s.mask, t["mask"])
        assert [r.line() for r in s.grasps] == [r.line() for r in t["grasps"]]
        for got, want in zip(s.grasps, t["grasps"]):
            for f in ("x", "y", "theta_deg", "opening", "jaw"):
                assert getattr(got, f) == pytest.approx(round(getattr(want, f), 2), abs=1e-9)


def test_iter_jacquard_object_filter(jacquard_root):
    root, _ = jacquard_root
    assert [s.image_id for s in iter_jacquard(root, ["objB"])] == ["2_objB", "10_objB"]
    with pytest.raises(BenchError, match="nope"):
        list(iter_jacquard(root, ["objA", "nope"]))


def test_missing_rgb_is_a_bench_error(jacquard_root):
    root, _ = jacquard_root
    (root / "objA" / "1_objA_RGB.png").unlink()
    with pytest.raises(BenchError, match="1_objA_RGB.png"):
        list(iter_jacquard(root))


def test_integer_depth_is_refused(jacquard_root):
    root, _ = jacquard_root
    p = root / "objA" / "0_objA_perfect_depth.tiff"
    cv2.imwrite(str(p), np.full((H, W), 700, np.uint16))
    with pytest.raises(BenchError, match="0_objA_perfect_depth.tiff.*uint16"):
        list(iter_jacquard(root))


def test_bad_grasp_line_names_the_file_and_line(tmp_path, jacquard_root):
    p = tmp_path / "3_x_grasps.txt"
    p.write_text("1;2;3;4;5\n1;2;three;4;5\n")
    with pytest.raises(BenchError) as e:
        read_grasps_txt(p)
    msg = str(e.value)
    assert str(p) in msg and ":2:" in msg and "\n" not in msg
    p.write_text("1;2;3;4\n")
    with pytest.raises(BenchError, match="3_x_grasps.txt:1"):
        read_grasps_txt(p)
    p.write_text("1;2;nan;4;5\n")
    with pytest.raises(BenchError, match="finite"):
        read_grasps_txt(p)
    root, _ = jacquard_root
    bad = root / "objA" / "1_objA_grasps.txt"
    bad.write_text("oops\n")
    with pytest.raises(BenchError, match="1_objA_grasps.txt"):
        list(iter_jacquard(root))


def test_theta_sign_agrees_with_double_dot(tmp_path):
    # Project convention (bench/grasp.py): theta in pixel axes (y down), so +30 degrees
    # puts p2 below p1 (positive image y), and the reader keeps the line's theta unchanged.
    p = tmp_path / "g.txt"
    p.write_text("100.00;50.00;30.00;40.00;10.00\n")
    (r,) = read_grasps_txt(p)
    dd = r.to_double_dot()
    dx, dy = dd.p2[0] - dd.p1[0], dd.p2[1] - dd.p1[1]
    assert dy > 0 and dx > 0
    assert dx == pytest.approx(40 * math.cos(math.radians(30)))
    assert dy == pytest.approx(40 * math.sin(math.radians(30)))


def _ggcnn_jacquard_fingertip_step(theta_deg: float, opening: float) -> tuple[float, float]:
    """What GG-CNN's Jacquard loader does, re-derived: angle a = -theta (radians), then its
    Grasp.as_gr steps from p0 to p1 by (drow, dcol) = (-L sin a, L cos a). Returns (dx, dy)."""
    a = -math.radians(theta_deg)
    return opening * math.cos(a), -opening * math.sin(a)


@pytest.mark.parametrize("theta", [30.0, -60.0, 89.0])
def test_ggcnn_reads_a_jacquard_line_as_the_same_rectangle(theta):
    # GG-CNN/GR-ConvNet read a Jacquard theta of +30 as pointing down-right on screen; so
    # does our Rectangle. If this fails, our convention no longer matches the public loaders.
    dx, dy = _ggcnn_jacquard_fingertip_step(theta, 40.0)
    ours = Rectangle(0, 0, theta, 40, 10).axis * 40
    assert dx == pytest.approx(ours[0]) and dy == pytest.approx(ours[1])


CORNELL_RECTS = [Rectangle(320.5, 240.25, 0.0, 50.0, 20.0),
                 Rectangle(100.0, 200.0, 30.0, 40.0, 15.0),
                 Rectangle(400.0, 100.0, -75.5, 62.5, 25.0),
                 Rectangle(250.0, 300.0, 90.0, 30.0, 12.0)]


def _write_cpos(path: Path, rects: list[Rectangle], nan_after: int | None = None) -> None:
    lines = []
    for i, r in enumerate(rects):
        # Rectangle.corners(): p0->p1 along the opening, p1->p2 along the jaw (GG-CNN order)
        lines += [f"{x:.6f} {y:.6f}" for x, y in r.corners()]
        if nan_after == i:
            lines += ["NaN NaN", "1 2", "3 4", "5 6"]
    path.write_text("\n".join(lines) + "\n")


def _same_grasp(a: Rectangle, b: Rectangle) -> None:
    assert a.x == pytest.approx(b.x, abs=1e-4) and a.y == pytest.approx(b.y, abs=1e-4)
    assert normalize_theta(a.theta_deg - b.theta_deg) == pytest.approx(0.0, abs=1e-4)
    assert a.opening == pytest.approx(b.opening, abs=1e-4)
    assert a.jaw == pytest.approx(b.jaw, abs=1e-4)


def test_cornell_cpos_round_trip_and_nan_skip(tmp_path):
    p = tmp_path / "pcd0100cpos.txt"
    _write_cpos(p, CORNELL_RECTS, nan_after=1)
    got = read_cpos(p)
    assert len(got) == len(CORNELL_RECTS)  # the NaN rectangle is dropped, not the rest
    for g, want in zip(got, CORNELL_RECTS):
        _same_grasp(g, want)
        assert -90 < g.theta_deg <= 90


def test_cornell_angle_from_hand_written_corners(tmp_path):
    # corners typed by hand, y down: first edge goes right and up by 45 degrees on screen,
    # which is -45 in pixel axes
    p = tmp_path / "pcd0001cpos.txt"
    p.write_text("10 20\n20 10\n23 13\n13 23\n")
    (r,) = read_cpos(p)
    assert r.theta_deg == pytest.approx(-45.0)
    assert r.opening == pytest.approx(math.hypot(10, 10))
    assert r.jaw == pytest.approx(math.hypot(3, 3))
    assert (r.x, r.y) == pytest.approx((16.5, 16.5))


def test_cornell_bad_files(tmp_path):
    p = tmp_path / "pcd0002cpos.txt"
    p.write_text("1 2\n3 4\n5 6\n")
    with pytest.raises(BenchError, match="pcd0002cpos.txt.*multiple of 4"):
        read_cpos(p)
    p.write_text("1 2\n3 4\n5 6\n7\n")
    with pytest.raises(BenchError, match="pcd0002cpos.txt.*'7'"):
        read_cpos(p)


def test_iter_cornell_pairs_cpos_with_image(tmp_path):
    folder = tmp_path / "01"
    folder.mkdir()
    _write_cpos(folder / "pcd0100cpos.txt", CORNELL_RECTS[:2])
    bgr = np.zeros((H, W, 3), np.uint8)
    bgr[..., 0] = 255  # blue in OpenCV's order
    cv2.imwrite(str(folder / "pcd0100r.png"), bgr)
    (s,) = list(iter_cornell(tmp_path))
    assert s.image_id == "pcd0100" and s.source == "cornell" and s.depth is None
    assert tuple(s.rgb[0, 0]) == (0, 0, 255)
    assert len(s.grasps) == 2
    _write_cpos(folder / "pcd0101cpos.txt", CORNELL_RECTS[:1])  # no pcd0101r.png
    with pytest.raises(BenchError, match="pcd0101r.png"):
        list(iter_cornell(tmp_path))
