"""DD-Net's training targets, painted from double-dot grasps at the network's output stride.

Paper (Wang et al. 2021, Sec. "Data Labelling"): every fingertip c_i of every ground-truth
grasp g spreads an unnormalised rotated Gaussian
    s(p) = min(1, sum_g sum_i exp(-Q^T R(theta) Sigma^-1 R(theta)^T Q) / (sigma_x sigma_y)),
    Q = p - c_i,  Sigma = diag(sigma_x, sigma_y)^2,
with sigma_x = 1 along the grasp axis (so the label stays off the object) and
sigma_y = 0.75 h across it, h the jaw size. Both sigmas and h are in output pixels here.

With sigma_x * sigma_y > 1 an isolated fingertip would peak below 1 and never be a positive
of the focal loss (positives are s == 1, CornerNet's convention); so the fingertip's own
cell is set to 1, as CornerNet/CenterNet do with their normalised Gaussians.

Each fingertip also gets its orientation (the unit vector from the fingertip to the grasp
centre, regressed as cos and sin) and its sub-pixel offset (c/n - floor(c/n)) at its cell.
The centre map is the same Gaussian with sigma 1 in both directions, plus centre offsets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SIGMA_ALONG = 1.0  # sigma_x, output pixels
SIGMA_ACROSS_PER_JAW = 0.75  # sigma_y = 0.75 h
CENTRE_SIGMA = 1.0


@dataclass
class DDTargets:
    tip_heat: np.ndarray  # (H, W) float32 in [0, 1]
    tip_offset: np.ndarray  # (2, H, W): dx, dy in cells
    tip_orient: np.ndarray  # (2, H, W): cos, sin of the direction to the centre
    tip_mask: np.ndarray  # (H, W) float32: 1 where offset/orientation are defined
    centre_heat: np.ndarray  # (H, W)
    centre_offset: np.ndarray  # (2, H, W)
    centre_mask: np.ndarray  # (H, W)


def _gaussians(shape: tuple[int, int], centres: np.ndarray, axes: np.ndarray, sigma_along: np.ndarray,
               sigma_across: np.ndarray) -> np.ndarray:
    """Sum over points of exp(-(u^2/sx^2 + v^2/sy^2)) / (sx sy), u along the axis, v across;
    each point is painted in a window of 3 sigma (beyond it the value is below 1e-4)."""
    h, w = shape
    out = np.zeros(shape, np.float64)
    for (cx, cy), (ax, ay), sx, sy in zip(centres, axes, sigma_along, sigma_across):
        r = int(np.ceil(3 * max(sx, sy)))
        x0, x1 = max(0, int(cx) - r), min(w, int(cx) + r + 1)
        y0, y1 = max(0, int(cy) - r), min(h, int(cy) + r + 1)
        if x0 >= x1 or y0 >= y1:
            continue
        dx = np.arange(x0, x1)[None, :] - cx
        dy = np.arange(y0, y1)[:, None] - cy
        u = dx * ax + dy * ay
        v = -dx * ay + dy * ax
        out[y0:y1, x0:x1] += np.exp(-((u / sx) ** 2 + (v / sy) ** 2)) / (sx * sy)
    return out


def paint_targets(tips: np.ndarray, jaws: np.ndarray, shape: tuple[int, int], stride: int) -> DDTargets:
    """Targets for grasps given as fingertip pairs `tips` (G, 2, 2) (grasp, fingertip, xy) in
    input pixels and their jaw sizes `jaws` (G,) in input pixels, on an output grid `shape`."""
    h, w = shape
    t = DDTargets(np.zeros(shape, np.float32), np.zeros((2, h, w), np.float32), np.zeros((2, h, w), np.float32),
                  np.zeros(shape, np.float32), np.zeros(shape, np.float32), np.zeros((2, h, w), np.float32),
                  np.zeros(shape, np.float32))
    tips = np.asarray(tips, np.float64).reshape(-1, 2, 2) / stride
    jaws = np.asarray(jaws, np.float64).reshape(-1) / stride
    if len(tips) == 0:
        return t
    centres = tips.mean(axis=1)
    span = tips[:, 1] - tips[:, 0]
    length = np.linalg.norm(span, axis=1)
    keep = length > 1e-6
    tips, jaws, centres, span, length = tips[keep], jaws[keep], centres[keep], span[keep], length[keep]
    if len(tips) == 0:
        return t
    axis = span / length[:, None]
    # Gaussians are centred on the fingertip's cell: the peak is the positive, the offset the rest.
    points = np.floor(tips.reshape(-1, 2))
    point_axes = np.repeat(axis, 2, axis=0)
    sigma_x = np.full(len(points), SIGMA_ALONG)
    sigma_y = np.maximum(SIGMA_ACROSS_PER_JAW * np.repeat(jaws, 2), 1e-3)
    t.tip_heat[:] = np.minimum(1.0, _gaussians(shape, points, point_axes, sigma_x, sigma_y))
    cells = np.floor(centres)
    ones = np.full(len(cells), CENTRE_SIGMA)
    t.centre_heat[:] = np.minimum(1.0, _gaussians(shape, cells, axis, ones, ones))
    # Cells, offsets and orientations of each fingertip (later grasps overwrite a shared cell).
    to_centre = np.concatenate([axis, -axis], axis=0)  # tip 0 -> centre is +axis, tip 1 -> centre is -axis
    flat_tips = np.concatenate([tips[:, 0], tips[:, 1]], axis=0)
    cx, cy = np.floor(flat_tips[:, 0]).astype(int), np.floor(flat_tips[:, 1]).astype(int)
    inside = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
    cx, cy, frac, ori = cx[inside], cy[inside], flat_tips[inside] - np.floor(flat_tips[inside]), to_centre[inside]
    t.tip_heat[cy, cx] = 1.0
    t.tip_offset[:, cy, cx] = frac.T
    t.tip_orient[:, cy, cx] = ori.T
    t.tip_mask[cy, cx] = 1.0
    mx, my = cells[:, 0].astype(int), cells[:, 1].astype(int)
    inside = (mx >= 0) & (mx < w) & (my >= 0) & (my < h)
    mx, my, frac = mx[inside], my[inside], (centres - cells)[inside]
    t.centre_heat[my, mx] = 1.0
    t.centre_offset[:, my, mx] = frac.T
    t.centre_mask[my, mx] = 1.0
    return t


def paint_negatives(tips: np.ndarray, jaws: np.ndarray, shape: tuple[int, int], stride: int,
                    positives: np.ndarray) -> np.ndarray:
    """Where the fingertips of failed grasps (G, 2, 2; input pixels) fall, on the output grid:
    the same Gaussians as a positive's, capped at 1 and 1 at each fingertip's cell, and faded where a positive's target is
    (times 1 - positives), so that a cell both near a success and a failure keeps its label."""
    tips = np.asarray(tips, np.float64).reshape(-1, 2, 2) / stride
    jaws = np.asarray(jaws, np.float64).reshape(-1) / stride
    span = tips[:, 1] - tips[:, 0] if len(tips) else np.zeros((0, 2))
    length = np.linalg.norm(span, axis=1)
    keep = length > 1e-6
    if not keep.any():
        return np.zeros(shape, np.float32)
    tips, jaws, axis = tips[keep], jaws[keep], span[keep] / length[keep, None]
    points = np.floor(tips.reshape(-1, 2))
    sigma_y = np.maximum(SIGMA_ACROSS_PER_JAW * np.repeat(jaws, 2), 1e-3)
    heat = np.minimum(1.0, _gaussians(shape, points, np.repeat(axis, 2, axis=0), np.full(len(points), SIGMA_ALONG), sigma_y))
    cx, cy = points[:, 0].astype(int), points[:, 1].astype(int)
    inside = (cx >= 0) & (cx < shape[1]) & (cy >= 0) & (cy < shape[0])
    heat[cy[inside], cx[inside]] = 1.0  # a failed fingertip's own cell, as a positive's (module docstring)
    return (heat * (1.0 - positives)).astype(np.float32)
