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


def _box_image(rect: Rectangle):
    """A 96 px RGB-D image of a box, with `rect` as its only labelled grasp."""
    import cv2

    from policies.training.data import TrainingImage

    rgb = np.full((96, 96, 3), 60, np.uint8)
    depth = np.full((96, 96), 0.7, np.float32)
    body = Rectangle(rect.x, rect.y, rect.theta_deg + 90, rect.opening * 0.6, rect.opening * 1.4).corners()
    cv2.fillPoly(rgb, [body.astype(np.int32)], (220, 200, 40))
    cv2.fillPoly(depth, [body.astype(np.int32)], 0.66)
    dd = rect.to_double_dot()
    return TrainingImage("a/0_a", "a", rgb, depth, np.array([[dd.p1, dd.p2]], np.float32), np.array([rect.jaw]),
                         [rect])


@pytest.mark.parametrize("arch", ["ggcnn", "grconvnet"])
def test_tiny_rect_model_overfits_and_decodes_the_trained_grasp(arch: str) -> None:
    torch = pytest.importorskip("torch")
    from bench.metrics.rect import rect_correct
    from policies.rectangle.nets import RectNetConfig
    from policies.rectangle.train import RectMapTask, transform_rect
    from policies.training.views import invert, view_matrix

    torch.manual_seed(0)
    truth = Rectangle(48, 48, 30, 36, 10)
    task = RectMapTask(model=RectNetConfig(arch=arch, input_mode="rgbd", input_size=64, channels=8),
                       width_loss="labelled")
    image = _box_image(truth)
    model = task.build_model()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    x, t = task.batch([image] * 4, None)
    losses = []
    for _ in range(200):
        loss, _ = task.loss(model(x), t)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] / 10
    model.eval()
    with torch.no_grad():
        out = model(x[:1])
    maps = {k: out[k][0, 0].numpy() for k in ("quality", "cos2", "sin2", "width")}
    got = decode_rect_maps(maps["quality"], maps["cos2"], maps["sin2"], maps["width"], 1.0)
    assert got
    back = transform_rect(got[0], invert(view_matrix(image.depth.shape, 64)))
    assert rect_correct(back, [truth], match_jaw=True)


def test_labelled_width_loss_ignores_the_background() -> None:
    torch = pytest.importorskip("torch")
    from torch.nn import functional as F

    from policies.rectangle.train import width_loss_region

    m = paint_rect_maps([Rectangle(30, 30, 0, 45, 10)], (64, 64))
    target, quality = torch.from_numpy(m["width"]), torch.from_numpy(m["quality"])
    exact_on_grasp = target.clone()
    exact_on_grasp[quality == 0] = 0.7  # wrong, but only where nothing is decoded
    assert float(width_loss_region(F.mse_loss, exact_on_grasp, target, quality)) == 0.0
    assert float(F.mse_loss(exact_on_grasp, target)) > 0.1
    low = target * 0.5
    assert float(width_loss_region(F.mse_loss, low, target, quality)) == pytest.approx(
        float(((target[quality > 0] * 0.5) ** 2).mean()), rel=1e-5)


def test_rect_policy_can_drop_grasps_wider_than_the_stroke(monkeypatch) -> None:
    pytest.importorskip("torch")
    from bench.camera import MAX_OPENING_M
    from bench.policy import PolicyInput, load_policy
    from policies.common import metres_to_px
    from policies.rectangle import policy as rect_policy

    policy = load_policy("ggcnn", {"max_opening_m": str(MAX_OPENING_M)})
    depth = np.full((320, 320), 0.7, np.float32)
    K = np.array([[386.0, 0, 159.5], [0, 386.0, 159.5], [0, 0, 1]])
    obs = PolicyInput(rgb=np.zeros((320, 320, 3), np.uint8), depth=depth, mask=None, K=K, cam_pose=np.eye(4))
    size = policy.model_cfg.input_size
    narrow, wide = Rectangle(size / 2, size / 2, 0, 30, 10, 0.5), Rectangle(size / 2, size / 2, 0, 0.95 * size, 10, 0.9)
    monkeypatch.setattr(rect_policy, "decode_rect_maps", lambda *a, **k: [wide, narrow])
    got = policy.plan(obs)
    assert len(got) == 1 and got[0].score == 0.5
    assert got[0].opening <= metres_to_px(MAX_OPENING_M, obs)
    assert len(load_policy("ggcnn").plan(obs)) == 2  # the default keeps both, as the papers' decoders
