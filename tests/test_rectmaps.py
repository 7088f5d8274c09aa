"""GG-CNN / GR-ConvNet maps: painting from hand-made rectangles and decoding them back."""

from __future__ import annotations

import numpy as np
import pytest

from bench.grasp import Rectangle
from policies.rectangle.maps import WIDTH_SCALE_PX, decode_rect_maps, paint_rect_maps


def test_painting_fills_the_central_third_with_the_angle_and_width() -> None:
    r = Rectangle(50, 40, 0.0, 60, 10)  # opening along x: 60 px, jaw 10 px
    m = paint_rect_maps([r], (100, 100))
    on = m["quality"] > 0
    ys, xs = np.nonzero(on)
    assert xs.min() >= 50 - 10 - 1 and xs.max() <= 50 + 10 + 1  # a third of 60 px around x = 50
    assert ys.min() >= 40 - 5 - 1 and ys.max() <= 40 + 5 + 1  # the full jaw across
    assert 20 * 10 <= on.sum() <= 21 * 11  # fillPoly includes the boundary pixels
    assert np.allclose(m["cos2"][on], 1.0) and np.allclose(m["sin2"][on], 0.0)
    assert np.allclose(m["width"][on], 60 / WIDTH_SCALE_PX)


def test_angle_encoding_follows_graspbench_theta() -> None:
    """theta 45 (clockwise on screen, pixel axes): cos 2t = 0, sin 2t = +1; -45 gives -1."""
    for theta, sin2 in ((45.0, 1.0), (-45.0, -1.0), (90.0, 0.0)):
        m = paint_rect_maps([Rectangle(50, 50, theta, 45, 12)], (100, 100))
        on = m["quality"] > 0
        assert np.allclose(m["sin2"][on], sin2, atol=1e-6)


def test_decoding_returns_the_painted_grasp() -> None:
    truth = Rectangle(60, 45, -30.0, 54, 10)
    m = paint_rect_maps([truth], (120, 120))
    got = decode_rect_maps(m["quality"], m["cos2"], m["sin2"], m["width"], jaw_px=10)
    assert len(got) == 1
    g = got[0]
    assert abs(g.x - truth.x) <= 1 and abs(g.y - truth.y) <= 1
    assert g.theta_deg == pytest.approx(-30.0, abs=1.0) and g.opening == pytest.approx(54, abs=1.5)


def test_decoding_keeps_peaks_apart_and_above_threshold() -> None:
    m = paint_rect_maps([Rectangle(30, 30, 0, 30, 10), Rectangle(90, 90, 90, 30, 10)], (120, 120))
    got = decode_rect_maps(m["quality"], m["cos2"], m["sin2"], m["width"], jaw_px=10)
    assert len(got) == 2
    empty = decode_rect_maps(0.1 * m["quality"], m["cos2"], m["sin2"], m["width"], jaw_px=10)
    assert empty == []
