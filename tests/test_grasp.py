import math

import numpy as np
import pytest

from bench.camera import CameraConfig, world_to_pixel
from bench.grasp import DoubleDot, Rectangle, WorldGraspConfig, normalize_theta, to_world


@pytest.mark.parametrize("theta", [-89.0, -45.0, 0.0, 30.0, 90.0])
def test_rectangle_double_dot_round_trip(theta):
    r = Rectangle(120.5, 80.25, theta, 42.0, 10.0, 0.7)
    back = r.to_double_dot().to_rectangle(jaw=10.0)
    assert back.x == pytest.approx(r.x) and back.y == pytest.approx(r.y)
    assert back.theta_deg == pytest.approx(r.theta_deg) and back.opening == pytest.approx(r.opening)
    assert back.score == r.score


def test_double_dot_rectangle_round_trip_keeps_the_fingertips():
    dd = DoubleDot((10.0, 20.0), (40.0, 60.0), 0.5)
    back = dd.to_rectangle(jaw=8.0).to_double_dot()
    got = sorted([back.p1, back.p2])
    want = sorted([dd.p1, dd.p2])
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_theta_is_in_pixel_axes_and_folded():
    dd = Rectangle(0, 0, 30.0, 20, 5).to_double_dot()
    assert dd.p2[1] > dd.p1[1]  # +30 degrees points down-right: y grows downwards
    assert normalize_theta(-100.0) == pytest.approx(80.0)
    assert normalize_theta(270.0) == pytest.approx(90.0)
    assert Rectangle(0, 0, 120.0, 20, 5).to_double_dot().to_rectangle(5).theta_deg == pytest.approx(-60.0)


def test_line_format_round_trip():
    r = Rectangle(100.25, 50.5, -33.75, 40.0, 12.5)
    assert Rectangle.parse(r.line()) == r
    with pytest.raises(ValueError):
        Rectangle.parse("1;2;3")


def test_corners_span_opening_and_jaw():
    c = Rectangle(50, 50, 0.0, 40, 10).corners()
    assert c[:, 0].max() - c[:, 0].min() == pytest.approx(40)
    assert c[:, 1].max() - c[:, 1].min() == pytest.approx(10)


def test_to_world_follows_the_depth_rule():
    cam = CameraConfig()
    depth = np.full((cam.image_height, cam.width), cam.height, np.float32)  # table at z = 0
    depth[100:140, 100:220] = cam.height - 0.08  # a block 8 cm tall
    g = Rectangle(160, 120, 90.0, 50, 10)  # across the 4 cm (vertical in the image)
    wg = to_world(g, depth, cam.K, cam.pose)
    rule = WorldGraspConfig()
    assert wg.position[2] == pytest.approx(0.08 - rule.depth_below_top, abs=1e-6)
    u, v, _ = world_to_pixel(wg.position, cam.K, cam.pose)
    assert (u, v) == pytest.approx((160, 120), abs=1e-6)
    np.testing.assert_allclose(wg.approach, [0, 0, -1])
    np.testing.assert_allclose(np.abs(wg.axis), [0, 1, 0], atol=1e-9)  # image y is world -y
    assert wg.opening == pytest.approx(50 * (cam.height - wg.position[2]) / cam.K[0, 0])
    R = wg.rotation()
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_to_world_never_goes_below_the_support():
    cam = CameraConfig()
    depth = np.full((cam.image_height, cam.width), cam.height, np.float32)
    depth[110:130, 150:170] = cam.height - 0.01  # a 1 cm flat object
    wg = to_world(Rectangle(160, 120, 0.0, 30, 10), depth, cam.K, cam.pose)
    assert wg.position[2] == pytest.approx(WorldGraspConfig().support_clearance, abs=1e-6)
    assert math.isfinite(wg.opening)
