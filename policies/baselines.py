"""Simple baselines: the floor (random) and a geometric heuristic (centroid)."""

from __future__ import annotations

import numpy as np

from bench.camera import JAW_M, MAX_OPENING_M
from bench.grasp import Rectangle
from bench.policy import PolicyInput
from policies.common import extent_along, metres_to_px, object_mask


class RandomAntipodal:
    """A random pixel of the object, a random angle, fingers just outside the object along
    that line: the floor every learned policy must beat."""

    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def plan(self, obs: PolicyInput) -> list[Rectangle]:
        mask = object_mask(obs)
        ys, xs = np.nonzero(mask)
        if len(xs) == 0:
            return []
        i = int(self.rng.integers(len(xs)))
        theta = float(self.rng.uniform(-90, 90))
        centre = np.array([xs[i], ys[i]], float)
        d = np.array([np.cos(np.radians(theta)), np.sin(np.radians(theta))])
        max_px = int(metres_to_px(MAX_OPENING_M, obs))
        neg, pos = extent_along(mask, centre, d, max_px)
        mid = centre + d * (pos - neg) / 2
        return [Rectangle(float(mid[0]), float(mid[1]), theta, neg + pos + 4, metres_to_px(JAW_M, obs))]


class MaskCentroid:
    """Grasp through the mask centroid across its minor axis, opening from the mask."""

    def plan(self, obs: PolicyInput) -> list[Rectangle]:
        mask = object_mask(obs)
        ys, xs = np.nonzero(mask)
        if len(xs) < 3:
            return []
        centre = np.array([xs.mean(), ys.mean()])
        pts = np.stack([xs - centre[0], ys - centre[1]])
        _, vecs = np.linalg.eigh(pts @ pts.T / len(xs))
        minor = vecs[:, 0]
        theta = float(np.degrees(np.arctan2(minor[1], minor[0])))
        max_px = int(metres_to_px(MAX_OPENING_M, obs))
        neg, pos = extent_along(mask, centre, minor, max_px)
        mid = centre + minor * (pos - neg) / 2
        return [Rectangle(float(mid[0]), float(mid[1]), theta, neg + pos + 4, metres_to_px(JAW_M, obs))]
