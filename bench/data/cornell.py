"""Cornell grasping data set reader: pcdNNNNcpos.txt (positive rectangles) + pcdNNNNr.png.

A cpos file holds 4 lines per rectangle, each "x y" (float pixels) of one corner, in order
around the rectangle. Conversion to a Rectangle follows GG-CNN's GraspRectangle (dougsm/ggcnn,
utils/dataset_processing/grasp.py; GR-ConvNet's skumra/robotic-grasping has the same code):
  centre  = mean of the 4 corners
  theta   = angle of the edge p0 -> p1 in pixel axes (y down): atan2(dy, dx), the
            Rectangle convention (bench/grasp.py); GG-CNN's own `angle` is the negative,
            atan2(-dy, dx), counter-clockwise on screen. Folded into (-90, 90].
  opening = |p1 - p0|  (GG-CNN's `length`, "along the axis of the grasp", the finger gap)
  jaw     = |p2 - p1|  (GG-CNN's `width`, across the axis, the finger size)
So the first edge runs along the opening direction, and Rectangle.corners() lists corners in
this same order. Unlike GG-CNN, corners are not rounded to integer pixels here.
Cornell files carry corners, not angles, so only the sign of the derived angle differs
from GG-CNN's internal one; the rectangle itself is the same.

Rectangles with a NaN coordinate (a few files have them) are skipped, as GG-CNN does.
Depth is not read (depth=None): Cornell's depth is a point cloud (pcdNNNN.txt) that needs a
projection to become an image. Cornell has no object ids per file (those live in z.txt), so
object_id is the image id; object-wise splits need that mapping.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from bench.data.samples import GraspSample
from bench.errors import BenchError
from bench.grasp import Rectangle, normalize_theta

_CPOS = re.compile(r"^(pcd\d+)cpos\.txt$")


def corners_to_rectangle(p: np.ndarray) -> Rectangle:
    """A (4, 2) array of (x, y) corners, GG-CNN order, to a Rectangle."""
    centre = p.mean(axis=0)
    e01, e12 = p[1] - p[0], p[2] - p[1]
    theta = normalize_theta(math.degrees(math.atan2(e01[1], e01[0])))  # pixel axes, y down
    return Rectangle(float(centre[0]), float(centre[1]), theta,
                     float(np.hypot(*e01)), float(np.hypot(*e12)))


def read_cpos(path: str | Path) -> list[Rectangle]:
    path = Path(path)
    try:
        lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    except FileNotFoundError:
        raise BenchError(f"{path}: grasp file is missing") from None
    except (OSError, UnicodeDecodeError) as e:
        raise BenchError(f"{path}: cannot read grasp file ({e.__class__.__name__})") from None
    if len(lines) % 4:
        raise BenchError(f"{path}: {len(lines)} corner lines, expected a multiple of 4")
    pts = np.empty((len(lines), 2))
    for i, line in enumerate(lines):
        parts = line.split()
        try:
            if len(parts) != 2:
                raise ValueError
            pts[i] = [float(parts[0]), float(parts[1])]
        except ValueError:
            raise BenchError(f"{path}: bad corner line {line.strip()!r}, expected 'x y'") from None
    rects = []
    for quad in pts.reshape(-1, 4, 2):
        if np.isnan(quad).any():
            continue  # known annotation artefact: drop the whole rectangle
        rects.append(corners_to_rectangle(quad))
    return rects


def iter_cornell(root: str | Path) -> Iterator[GraspSample]:
    """Yield every pcdNNNNcpos.txt under root (recursively, sorted) with its pcdNNNNr.png."""
    root = Path(root)
    if not root.is_dir():
        raise BenchError(f"{root}: Cornell root is not a folder")
    files = sorted((f for f in root.rglob("pcd*cpos.txt") if _CPOS.match(f.name)),
                   key=lambda f: (f.name, str(f)))
    if not files:
        raise BenchError(f"{root}: no Cornell grasp files (pcdNNNNcpos.txt) found")
    for f in files:
        image_id = _CPOS.match(f.name).group(1)
        img_path = f.with_name(f"{image_id}r.png")
        bgr = cv2.imread(str(img_path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise BenchError(f"{img_path}: missing or not a readable image")
        yield GraspSample(image_id=image_id, object_id=image_id,
                          rgb=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), depth=None, mask=None,
                          grasps=read_cpos(f), source="cornell")
