"""How well a rectangle network's decoded openings follow the labels:
`python -m policies.rectangle.diagnose WEIGHTS DATA [--split val]`.

For each image of the split: the top-ranked decoded grasp, the labelled grasp nearest to its
centre, and whether it passes the rectangle metric. Prints the rectangle metric, the
correlation of decoded and labelled openings and their 10/50/90th percentiles; a width map
that has not learned shows a near-constant opening and no (or a negative) correlation.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from bench.metrics.rect import rect_correct
from policies.rectangle.policy import RectMapPolicy
from policies.training.data import load_images, read_splits


def opening_agreement(weights: Path, data: Path, split: str = "val") -> dict:
    policy = RectMapPolicy(weights=str(weights))  # the policy's own inference and decoding
    images = load_images(data, split, read_splits(data), show_progress=False)
    predicted, labelled, correct = [], [], 0
    for im in images:
        rects = policy.image_rects(im.rgb, im.depth)
        if not rects or not im.rects:
            continue
        top = rects[0]
        nearest = min(im.rects, key=lambda g: np.hypot(g.x - top.x, g.y - top.y))
        predicted.append(top.opening)
        labelled.append(nearest.opening)
        correct += rect_correct(top, im.rects, match_jaw=True)
    return {"images": len(images), "decoded": len(predicted), "rect_correct": correct,
            "opening_correlation": float(np.corrcoef(predicted, labelled)[0, 1]) if len(predicted) > 1 else float("nan"),
            "median_opening_ratio": float(np.median(np.array(predicted) / np.array(labelled))),
            "decoded_opening_px_p10_50_90": np.percentile(predicted, [10, 50, 90]).round(1).tolist(),
            "labelled_opening_px_p10_50_90": np.percentile(labelled, [10, 50, 90]).round(1).tolist()}


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m policies.rectangle.diagnose", description=__doc__.splitlines()[0])
    ap.add_argument("weights")
    ap.add_argument("data")
    ap.add_argument("--split", default="val", choices=["train", "val", "test"])
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    r = opening_agreement(Path(args.weights), Path(args.data), args.split)
    print(f"{args.weights} on {args.split}: rectangle metric {r['rect_correct']}/{r['images']}; opening correlation "
          f"{r['opening_correlation']:.2f}; median decoded/labelled {r['median_opening_ratio']:.2f}; decoded openings (p10/50/90) {r['decoded_opening_px_p10_50_90']} px, "
          f"labelled {r['labelled_opening_px_p10_50_90']} px")


if __name__ == "__main__":
    main()
