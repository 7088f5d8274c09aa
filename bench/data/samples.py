"""One annotated image of a planar-grasp data set, whatever data set it came from."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bench.grasp import Rectangle


@dataclass
class GraspSample:
    image_id: str  # unique within its data set, e.g. "3_1a2b3c" for Jacquard
    object_id: str  # what object-wise splits group by
    rgb: np.ndarray  # (H, W, 3) uint8, RGB channel order (not OpenCV's BGR)
    depth: np.ndarray | None  # (H, W) float32, metres from the camera; None when not read
    mask: np.ndarray | None  # (H, W) bool, True on the object; None when absent
    grasps: list[Rectangle] = field(default_factory=list)  # positive grasps, pixels
    source: str = ""  # "jacquard", "cornell", ...
