"""The pixel-wise rectangle representation of GG-CNN and GR-ConvNet, in one place: painting
the four maps (quality, cos 2theta, sin 2theta, width) from rectangles, and decoding maps
back to ranked Rectangles. Used by the `ggcnn` and `grconvnet` policies (policies/rectangle/).

Conventions (they must agree with how graspbench reads Jacquard lines, bench/grasp.py):
theta is graspbench's, in pixel axes (x right, y down), so a positive theta turns clockwise
on screen. The maps encode cos(2 theta) and sin(2 theta) of that theta. GG-CNN's and
GR-ConvNet's own loaders keep the counter-clockwise angle a = -theta, so their sin map is
the negative of ours and their cos map the same; decoding here returns our theta, which
Rectangle.line() writes back as Jacquard writes it.
Width: the opening in input pixels divided by WIDTH_SCALE_PX = 150 (both papers' scale),
so 1.0 is 150 px.
Targets: each rectangle paints its central third along the opening axis (full jaw size
across it), quality 1 there; where rectangles overlap the last one painted wins, as in the
public loaders.
Decoding: Gaussian smoothing (sigma 2 on quality and angle maps, 1 on width, as the public
post-processing), then local maxima of quality at least MIN_DISTANCE_PX apart and above
THRESHOLD (20 px and 0.2 in the public code, at 300 px input), best first.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from bench.grasp import Rectangle, normalize_theta

WIDTH_SCALE_PX = 150.0


@dataclass(frozen=True)
class RectDecodeConfig:
    quality_sigma: float = 2.0
    angle_sigma: float = 2.0
    width_sigma: float = 1.0
    min_distance_px: int = 20
    threshold: float = 0.2
    max_grasps: int = 20


def paint_rect_maps(rects: list[Rectangle], shape: tuple[int, int]) -> dict[str, np.ndarray]:
    """quality, cos2, sin2, width (each (H, W) float32) from rectangles in input pixels."""
    h, w = shape
    maps = {k: np.zeros(shape, np.float32) for k in ("quality", "cos2", "sin2", "width")}
    for r in rects:
        third = Rectangle(r.x, r.y, r.theta_deg, r.opening / 3, r.jaw)
        mask = np.zeros(shape, np.uint8)
        cv2.fillPoly(mask, [np.round(third.corners()).astype(np.int32)], 1)
        on = mask.astype(bool)
        t = np.radians(r.theta_deg)
        maps["quality"][on] = 1.0
        maps["cos2"][on] = np.cos(2 * t)
        maps["sin2"][on] = np.sin(2 * t)
        maps["width"][on] = min(r.opening / WIDTH_SCALE_PX, 1.0)
    return maps


def _smooth(m: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return m.astype(np.float32)
    return cv2.GaussianBlur(m.astype(np.float32), (0, 0), sigmaX=sigma, borderType=cv2.BORDER_REFLECT)


def decode_rect_maps(quality: np.ndarray, cos2: np.ndarray, sin2: np.ndarray, width: np.ndarray,
                     jaw_px: float, cfg: RectDecodeConfig | None = None) -> list[Rectangle]:
    """Ranked Rectangles (input pixels) at the local maxima of the smoothed quality map."""
    cfg = cfg or RectDecodeConfig()
    q = _smooth(quality, cfg.quality_sigma)
    angle = 0.5 * np.arctan2(_smooth(sin2, cfg.angle_sigma), _smooth(cos2, cfg.angle_sigma))
    wd = _smooth(width, cfg.width_sigma) * WIDTH_SCALE_PX
    k = 2 * cfg.min_distance_px + 1
    peaks = (q == cv2.dilate(q, np.ones((k, k), np.uint8))) & (q >= cfg.threshold)
    ys, xs = np.nonzero(peaks)
    order = np.argsort(-q[ys, xs], kind="stable")[: cfg.max_grasps]
    return [Rectangle(float(xs[i]), float(ys[i]), normalize_theta(float(np.degrees(angle[ys[i], xs[i]]))),
                      float(max(wd[ys[i], xs[i]], 1.0)), float(jaw_px), float(q[ys[i], xs[i]])) for i in order]
