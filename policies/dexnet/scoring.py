"""Scorers for Dex-Net-style grasps (contacts p1, p2 in pixels, vectorised over N grasps).

Analytic (no weights): friction-cone alignment of the contact normals with the grasp axis
(1 at perfect alignment, 0 at the cone's edge or beyond) times closeness to the centroid of
the object's visible region (1 at the centroid, falling linearly to 0 at `centroid_scale_px`).
Learned: the GQ-CNN-like network's success probability on the aligned crop.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from bench.depth_image import height_gradients
from bench.grasp import Rectangle
from policies.dexnet.sampler import AntipodalConfig


def analytic_scores(depth: np.ndarray, mask: np.ndarray, p1: np.ndarray, p2: np.ndarray,
                    cfg: AntipodalConfig, centroid_scale_px: float = 60.0) -> np.ndarray:
    gx, gy, _ = height_gradients(depth, cfg.sigma, cfg.downsample)
    ds = cfg.downsample
    h, w = gx.shape

    def normal_at(p: np.ndarray) -> np.ndarray:
        x = np.clip(np.round(p[:, 0] / ds).astype(int), 0, w - 1)
        y = np.clip(np.round(p[:, 1] / ds).astype(int), 0, h - 1)
        g = -np.stack([gx[y, x], gy[y, x]], 1)  # outward: downhill
        mag = np.linalg.norm(g, axis=1, keepdims=True)
        return np.where(mag > cfg.edge_gradient, g / np.maximum(mag, 1e-12), 0.0)

    v = p2 - p1
    v = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)
    cos_cone = math.cos(math.atan(cfg.friction_coef))
    c1 = np.sum(normal_at(p1) * -v, axis=1)
    c2 = np.sum(normal_at(p2) * v, axis=1)
    align = np.clip((np.minimum(c1, c2) - cos_cone) / (1 - cos_cone), 0, 1)
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return align
    centroid = np.array([xs.mean(), ys.mean()])
    dist = np.linalg.norm((p1 + p2) / 2 - centroid, axis=1)
    return align * np.clip(1 - dist / centroid_scale_px, 0, 1)


def learned_scores(model: torch.nn.Module, depth: np.ndarray, rects: list[Rectangle]) -> np.ndarray:
    from policies.dexnet.train import grasp_inputs

    crops, heights = grasp_inputs(depth, rects)
    if not len(crops):
        return np.zeros(0)
    with torch.inference_mode():
        logits = model(torch.from_numpy(crops[:, None]), torch.from_numpy(heights[:, None]))
    return torch.sigmoid(logits).numpy().astype(np.float64)
