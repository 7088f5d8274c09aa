"""Depth-image geometry shared by the candidate samplers: the height above the table and its
gradients, whose edges are where a finger can push against an object."""

from __future__ import annotations

import cv2
import numpy as np


def height_gradients(depth: np.ndarray, sigma: float = 1.0, downsample: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x and y gradients and their magnitude of the height above the table (the image's 95th
    percentile depth), in metres per pixel of the (down-sampled) image: smoothed (Gaussian,
    `sigma` px), down-sampled by `downsample`, then Sobel / 8. The gradient points uphill,
    into an object, so an edge's outward normal is its negative. Shared by the labelling sampler
    (bench/labelling/sampler.py) and the Dex-Net policy's (policies/dexnet/sampler.py)."""
    table = float(np.percentile(depth, 95))
    height = cv2.GaussianBlur(np.clip(table - depth, 0, None).astype(np.float32), (0, 0), sigma)
    if downsample > 1:
        height = np.ascontiguousarray(height[::downsample, ::downsample])
    gx = cv2.Sobel(height, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(height, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    return gx, gy, np.hypot(gx, gy)
