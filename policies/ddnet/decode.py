"""DD-Net's inference (the paper's Algorithm 1), vectorised over all fingertip pairs.

1. top-k fingertips (k = 70) and top-k centres after 3x3 peak suppression, refined by the offsets;
2. all pairs of fingertips;
3. orientation matching: each fingertip's predicted direction to the grasp centre must lie
   within `orientation_threshold_deg` of the direction to the other fingertip;
4. centre matching: the pair's central region (a circle at the midpoint, radius 1/3 of the
   fingertip distance) must hold a centre candidate;
5. openings wider than the gripper's or narrower than 2 px are dropped;
6. score = fingertip score + fingertip score + centre score, ranked.
The paper gives no orientation threshold; 30 degrees is ours (an option). Centre candidates
are the top-k centre peaks scoring at least `min_centre_score` (the paper takes top-k; a
floor keeps near-zero peaks of an empty map from matching everything).

Fingertip floor (`min_tip_score`, not the paper's; 0, the paper's top-k, by default): the matching
stages consider only pairs whose two fingertips score at least this. Of the top-k peaks most are
near zero (the table, the image border), and two of them can pass orientation matching by chance
while the object's confident fingertips do not: the matched "grasp" is then a pair of noise on the
table. The floor keeps such pairs from outranking the fallback on the object.

Fallback (`fallback=True`, not the paper's): when steps 3-4 leave no pair, the best pairs that
pass orientation matching alone are returned, else the best pairs of any fingertips within
the opening limits, scored as step 6 with the centre map at the midpoint. The paper's strict
grouping (`fallback=False`) answers nothing then, which the trial scores `no_grasp`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as F


@dataclass(frozen=True)
class DecodeConfig:
    top_k: int = 70
    centre_top_k: int = 70
    orientation_matching: bool = True
    centre_matching: bool = True
    orientation_threshold_deg: float = 30.0
    centre_radius_fraction: float = 1 / 3
    min_centre_score: float = 0.1
    min_tip_score: float = 0.0  # module docstring (the fingertip floor)
    min_opening_px: float = 2.0
    max_grasps: int = 20
    fallback: bool = False  # module docstring


@dataclass
class Peaks:
    xy: np.ndarray  # (k, 2) refined positions, input pixels
    score: np.ndarray  # (k,)
    orient: np.ndarray | None  # (k, 2) unit direction to the centre (fingertips only)


def peaks(heat: torch.Tensor, offset: torch.Tensor, k: int, stride: int, orient: torch.Tensor | None = None) -> Peaks:
    """Top-k local maxima of a (H, W) probability map, refined by the (2, H, W) offsets."""
    h, w = heat.shape
    pooled = F.max_pool2d(heat[None, None], 3, stride=1, padding=1)[0, 0]
    suppressed = torch.where(pooled == heat, heat, torch.zeros_like(heat)).flatten()
    k = min(k, suppressed.numel())
    score, idx = torch.topk(suppressed, k)
    ys, xs = idx // w, idx % w
    off = offset[:, ys, xs]
    xy = torch.stack([(xs + off[0]) * stride, (ys + off[1]) * stride], dim=1)
    ori = None
    if orient is not None:
        o = orient[:, ys, xs].T
        ori = (o / o.norm(dim=1, keepdim=True).clamp(min=1e-6)).numpy()
    return Peaks(xy.numpy().astype(np.float64), score.numpy().astype(np.float64), ori)


@dataclass
class Pairs:
    p1: np.ndarray  # (n, 2)
    p2: np.ndarray
    score: np.ndarray  # (n,)
    stage: str = "matched"  # which pairs answered: matched | orientation-only | any (the fallback's)


def group(tips: Peaks, centres: Peaks, centre_map: np.ndarray, stride: int, max_opening_px: float,
          cfg: DecodeConfig) -> Pairs:
    """Steps 2-6: every pair i < j of fingertips, filtered and scored, best first."""
    i, j = np.triu_indices(len(tips.score), k=1)
    p1, p2 = tips.xy[i], tips.xy[j]
    span = p2 - p1
    dist = np.linalg.norm(span, axis=1)
    in_range = (dist >= cfg.min_opening_px) & (dist <= max_opening_px)
    unit = span / np.maximum(dist, 1e-9)[:, None]
    oriented = np.ones(len(dist), bool)
    if cfg.orientation_matching and tips.orient is not None:
        cos_t = np.cos(np.radians(cfg.orientation_threshold_deg))
        oriented = (np.sum(tips.orient[i] * unit, axis=1) >= cos_t) & (np.sum(tips.orient[j] * -unit, axis=1) >= cos_t)
    mid = (p1 + p2) / 2
    h, w = centre_map.shape
    at_mid = centre_map[np.clip((mid[:, 1] / stride).astype(int), 0, h - 1),
                        np.clip((mid[:, 0] / stride).astype(int), 0, w - 1)]
    centred = np.ones(len(dist), bool)
    centre_score = at_mid  # without centre matching no candidates are consulted: the map at the midpoint scores
    if cfg.centre_matching:
        valid = centres.score >= cfg.min_centre_score
        cxy, cs = centres.xy[valid], centres.score[valid]
        if len(cs) == 0:
            centred = np.zeros(len(dist), bool)
            centre_score = np.zeros(len(dist))
        else:
            d = np.linalg.norm(mid[:, None, :] - cxy[None, :, :], axis=2)  # (pairs, centres)
            inside = d <= (cfg.centre_radius_fraction * dist)[:, None]
            centred = inside.any(axis=1)
            centre_score = np.where(inside, cs[None, :], 0.0).max(axis=1)
    score = tips.score[i] + tips.score[j] + centre_score
    confident = (tips.score[i] >= cfg.min_tip_score) & (tips.score[j] >= cfg.min_tip_score)
    stages = [("matched", in_range & oriented & centred & confident, score)]
    if cfg.fallback:
        loose = tips.score[i] + tips.score[j] + at_mid
        stages += [("orientation-only", in_range & oriented & confident, loose), ("any", in_range, loose)]
    for stage, keep, ranked_by in stages:
        idx = np.flatnonzero(keep)
        if len(idx):
            idx = idx[np.argsort(-ranked_by[idx], kind="stable")][: cfg.max_grasps]
            return Pairs(p1[idx], p2[idx], ranked_by[idx], stage)
    return Pairs(p1[:0], p2[:0], score[:0])


def decode(out: dict[str, torch.Tensor], stride: int, max_opening_px: float, cfg: DecodeConfig) -> Pairs:
    """Network outputs of one image (batch dimension 1) to ranked fingertip pairs (input px)."""
    tip_heat = torch.sigmoid(out["tip_heat"][0, 0])
    centre_heat = torch.sigmoid(out["centre_heat"][0, 0])
    tips = peaks(tip_heat, out["tip_offset"][0], cfg.top_k, stride, out["tip_orient"][0])
    centres = peaks(centre_heat, out["centre_offset"][0], cfg.centre_top_k, stride)
    return group(tips, centres, centre_heat.numpy(), stride, max_opening_px, cfg)
