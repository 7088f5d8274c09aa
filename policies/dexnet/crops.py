"""GQ-CNN's input: a depth crop centred on the grasp and turned so that its axis is
horizontal, relative to the grasp depth, plus the grasp depth itself.

Dex-Net crops 96 x 96 px of a 640 px image (about 12 cm at its camera) and scales it to
32 x 32; here CROP_PX = 64 px of graspbench's 320 px image (11.6 cm at the table) becomes
32 x 32. Depth in the crop is (depth - grasp depth) in metres, so 0 is where the fingertips go.
"""

from __future__ import annotations

import cv2
import numpy as np

CROP_PX = 64
OUT_PX = 32


def aligned_crops(depth: np.ndarray, centres: np.ndarray, thetas_deg: np.ndarray, grasp_depths: np.ndarray,
                  crop_px: int = CROP_PX, out_px: int = OUT_PX) -> np.ndarray:
    """(N, out_px, out_px) float32 crops; pixels outside the image read as the nearest edge."""
    n = len(centres)
    out = np.empty((n, out_px, out_px), np.float32)
    scale = out_px / crop_px
    c_out = (out_px - 1) / 2
    src = depth.astype(np.float32)
    for k in range(n):
        # Rotate by -theta about the grasp centre (the axis becomes +x), scale, centre the output.
        M = cv2.getRotationMatrix2D((float(centres[k, 0]), float(centres[k, 1])), float(thetas_deg[k]), scale)
        M[0, 2] += c_out - centres[k, 0]
        M[1, 2] += c_out - centres[k, 1]
        out[k] = cv2.warpAffine(src, M, (out_px, out_px), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out - grasp_depths.astype(np.float32)[:, None, None]
