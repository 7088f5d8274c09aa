"""Dex-Net 2.0's antipodal grasp sampler on a depth image, vectorised.

As GQ-CNN's sampler finds grasps (Mahler et al. 2017; the gqcnn replication config):
1. the depth image is smoothed (Gaussian, sigma 1 px) and down-sampled 2x;
2. edge pixels are where the depth gradient exceeds 0.0025 m per (down-sampled) pixel, near
   the object; their outward surface normals point downhill. The gradients are the labelling
   sampler's (bench.depth_image.height_gradients: height above the table, Sobel), one
   code for both;
3. pairs of edge pixels whose connecting line lies inside the friction cone (mu 0.8) of both
   normals, pointing into the object at both ends, and whose width fits the gripper, are
   antipodal grasps; at most `max_candidates`, at least `border_px` from the image border
   (45 px at 640 px wide in Dex-Net: 22 px at graspbench's 320);
4. the grasp depth is the surface between the contacts plus U(0.5, 4) cm.
Everything is array arithmetic over all pairs of up to `max_edge_points` edge pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from bench.camera import MAX_OPENING_M, metres_to_px, object_depth
from bench.depth_image import height_gradients


@dataclass(frozen=True)
class AntipodalConfig:
    sigma: float = 1.0
    downsample: int = 2
    edge_gradient: float = 0.0025  # m per down-sampled pixel
    friction_coef: float = 0.8
    max_candidates: int = 4000
    border_px: int = 22
    max_opening_m: float = MAX_OPENING_M
    finger_margin_px: float = 3.0  # the fingers go this far outside each contact
    depth_offset_m: tuple[float, float] = (0.005, 0.04)
    max_edge_points: int = 600


@dataclass
class Candidates:
    """Antipodal grasps, full-resolution pixels: contacts p1, p2 (N, 2), grasp depth (N,) m."""

    p1: np.ndarray
    p2: np.ndarray
    depth: np.ndarray

    def __len__(self) -> int:
        return len(self.depth)

    @property
    def centre(self) -> np.ndarray:
        return (self.p1 + self.p2) / 2

    @property
    def theta_deg(self) -> np.ndarray:
        d = self.p2 - self.p1
        t = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
        return (t + 90.0) % 180.0 - 90.0


def surface_depth(depth: np.ndarray, p1: np.ndarray, p2: np.ndarray, samples: int = 16) -> np.ndarray:
    """The nearest surface (smallest depth) on each segment p1-p2, vectorised over pairs."""
    t = np.linspace(0, 1, samples)
    pts = p1[:, None, :] + t[None, :, None] * (p2 - p1)[:, None, :]
    h, w = depth.shape
    xs = np.clip(np.round(pts[..., 0]).astype(int), 0, w - 1)
    ys = np.clip(np.round(pts[..., 1]).astype(int), 0, h - 1)
    return depth[ys, xs].min(axis=1)


def sample_antipodal(depth: np.ndarray, mask: np.ndarray | None, K: np.ndarray, rng: np.random.Generator,
                     cfg: AntipodalConfig | None = None, n: int | None = None) -> Candidates:
    cfg = cfg or AntipodalConfig()
    n = cfg.max_candidates if n is None else n
    ds = cfg.downsample
    gx, gy, mag = height_gradients(depth, cfg.sigma, ds)  # the dataset sampler's, down-sampled
    edges = mag > cfg.edge_gradient
    if mask is not None:
        near = cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8))[::ds, ::ds] > 0
        edges &= near
    ys, xs = np.nonzero(edges)
    empty = Candidates(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
    if len(xs) < 2:
        return empty
    if len(xs) > cfg.max_edge_points:
        keep = rng.choice(len(xs), cfg.max_edge_points, replace=False)
        ys, xs = ys[keep], xs[keep]
    pts = np.stack([xs, ys], 1).astype(np.float64)
    normals = -np.stack([gx[ys, xs], gy[ys, xs]], 1) / mag[ys, xs][:, None]  # outward: downhill
    i, j = np.triu_indices(len(pts), k=1)
    v = pts[j] - pts[i]
    dist = np.linalg.norm(v, axis=1)
    v = v / np.maximum(dist, 1e-9)[:, None]
    cos_cone = math.cos(math.atan(cfg.friction_coef))
    # The line from contact i to contact j points into the object at i (against i's outward
    # normal) and out of it at j (along j's outward normal), each within the friction cone.
    antipodal = (np.sum(normals[i] * -v, axis=1) >= cos_cone) & (np.sum(normals[j] * v, axis=1) >= cos_cone)
    max_px = metres_to_px(cfg.max_opening_m, K, object_depth(depth, mask))
    width_full = dist * ds
    fits = (width_full + 2 * cfg.finger_margin_px <= max_px) & (width_full >= 2.0)
    sel = np.flatnonzero(antipodal & fits)
    p1, p2 = pts[i[sel]] * ds, pts[j[sel]] * ds
    h, w = depth.shape
    c = (p1 + p2) / 2
    b = cfg.border_px
    inside = (c[:, 0] >= b) & (c[:, 0] < w - b) & (c[:, 1] >= b) & (c[:, 1] < h - b)
    p1, p2 = p1[inside], p2[inside]
    if len(p1) > n:
        pick = rng.choice(len(p1), n, replace=False)
        p1, p2 = p1[pick], p2[pick]
    surface = surface_depth(depth, p1, p2)
    lo, hi = cfg.depth_offset_m
    return Candidates(p1, p2, surface + rng.uniform(lo, hi, size=len(p1)))
