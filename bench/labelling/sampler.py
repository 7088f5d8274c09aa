"""Grasp candidates for labelling: an antipodal sampler on depth edges and the mask.

Jacquard draws thousands of candidates per image from a heatmap of aligned image edges;
this sampler follows Dex-Net's antipodal depth sampler instead, which needs no training:
1. height above the table = table depth - depth, smoothed (Gaussian, sigma 1 px);
   edge pixels are where its gradient exceeds `edge_gradient` (m per pixel) near the object;
2. from a random edge pixel, walk into the object along the (inward) gradient, perturbed by
   up to the friction cone's half-angle, and pick, at random, one of the edge pixels on the
   far side whose gradient points back (normals within the friction cone of each other);
3. the fingers go `finger_margin_px` outside both contacts; openings over the gripper's
   maximum are dropped.
A share of `uniform_fraction` candidates is uniform (random object pixel, angle and opening)
so the data holds plenty of negatives of every kind. Near-duplicates (within 2 px and 5
degrees of a kept candidate) are removed, as Jacquard does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from bench.camera import JAW_M, MAX_OPENING_M, metres_to_px, object_depth
from bench.depth_image import height_gradients
from bench.grasp import Rectangle, normalize_theta


@dataclass(frozen=True)
class SamplerConfig:
    candidates: int = 100
    edge_gradient: float = 0.002  # m of height change per pixel
    friction_coef: float = 0.8  # Dex-Net's cone for pairing normals
    finger_margin_px: float = 3.0
    max_opening_m: float = MAX_OPENING_M
    jaw_m: float = JAW_M
    uniform_fraction: float = 0.2
    max_tries_factor: int = 20


def sample_candidates(depth: np.ndarray, mask: np.ndarray, K: np.ndarray, rng: np.random.Generator,
                      cfg: SamplerConfig | None = None) -> list[Rectangle]:
    cfg = cfg or SamplerConfig()
    gx, gy, mag = height_gradients(depth, sigma=1.0)
    near = cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    edges = (mag > cfg.edge_gradient) & near
    ey, ex = np.nonzero(edges)
    oy, ox = np.nonzero(mask)
    if len(ox) == 0:
        return []
    obj_depth = object_depth(depth, mask)
    max_px = metres_to_px(cfg.max_opening_m, K, obj_depth)
    jaw_px = metres_to_px(cfg.jaw_m, K, obj_depth)
    cone = math.atan(cfg.friction_coef)
    h, w = depth.shape
    kept: list[Rectangle] = []

    def add(r: Rectangle) -> None:
        for k in kept:
            if abs(k.x - r.x) < 2 and abs(k.y - r.y) < 2 and abs(normalize_theta(k.theta_deg - r.theta_deg)) < 5:
                return
        kept.append(r)

    n_uniform = int(round(cfg.candidates * cfg.uniform_fraction))
    tries = 0
    while len(kept) < cfg.candidates - n_uniform and len(ex) and tries < cfg.candidates * cfg.max_tries_factor:
        tries += 1
        i = int(rng.integers(len(ex)))
        p1 = np.array([ex[i], ey[i]], float)
        g = np.array([gx[ey[i], ex[i]], gy[ey[i], ex[i]]]) / mag[ey[i], ex[i]]  # points into the object
        ang = math.atan2(g[1], g[0]) + rng.uniform(-cone, cone) * 0.5
        d = np.array([math.cos(ang), math.sin(ang)])
        t = np.arange(2, int(max_px))
        pts = np.round(p1[None] + t[:, None] * d[None]).astype(int)
        ok = (pts[:, 0] >= 0) & (pts[:, 0] < w) & (pts[:, 1] >= 0) & (pts[:, 1] < h)
        pts, t = pts[ok], t[ok]
        on_edge = edges[pts[:, 1], pts[:, 0]]
        if not on_edge.any():
            continue
        gp = np.stack([gx[pts[:, 1], pts[:, 0]], gy[pts[:, 1], pts[:, 0]]], 1) / np.maximum(mag[pts[:, 1], pts[:, 0]], 1e-9)[:, None]
        opposite = on_edge & (gp @ d < -math.cos(cone)) & (gp @ -g > math.cos(2 * cone))
        idx = np.flatnonzero(opposite)
        if len(idx) == 0:
            continue
        j = int(rng.choice(idx))
        p2 = pts[j].astype(float)
        opening = float(np.linalg.norm(p2 - p1)) + 2 * cfg.finger_margin_px
        if opening > max_px:
            continue
        c = (p1 + p2) / 2
        add(Rectangle(float(c[0]), float(c[1]), normalize_theta(math.degrees(ang)), round(opening, 2), jaw_px))
    while len(kept) < cfg.candidates and tries < cfg.candidates * cfg.max_tries_factor * 2:
        tries += 1
        i = int(rng.integers(len(ox)))
        add(Rectangle(float(ox[i]), float(oy[i]), float(rng.uniform(-90, 90)),
                      float(rng.uniform(0.2, 1.0) * max_px), jaw_px))
    return kept
