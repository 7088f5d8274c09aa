"""The `bench train dexnet` task: GQ-CNN-like scoring of `bench dataset`'s labelled
candidates (positives and negatives from <image>_candidates.jsonl; sim_error outcomes are
left out), with the object-wise split. Each candidate becomes its aligned depth crop at the
depth the harness executes it (bench.grasp.grasp_depths), plus the fingertips' height above
the support; the loss is binary cross-entropy; the validation figure is the ROC AUC."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from sklearn.metrics import roc_auc_score
from torch.nn import functional as F

from bench.grasp import Rectangle, grasp_depths
from policies.dexnet.crops import aligned_crops
from policies.dexnet.model import GQCNN, GQConfig
from policies.training.data import TrainingImage


def grasp_inputs(depth: np.ndarray, rects: list[Rectangle]) -> tuple[np.ndarray, np.ndarray]:
    """Crops (N, 32, 32) and heights above the support (N,) of rectangles, at the rule's depth."""
    if not rects:
        return np.zeros((0, 32, 32), np.float32), np.zeros(0, np.float32)
    d = np.array([grasp_depths(r, depth) for r in rects], np.float32)
    centres = np.array([[r.x, r.y] for r in rects], np.float64)
    thetas = np.array([r.theta_deg for r in rects], np.float64)
    return aligned_crops(depth, centres, thetas, d[:, 0]), d[:, 1] - d[:, 0]


@dataclass(frozen=True)
class DexNetTask:
    model: GQConfig = field(default_factory=GQConfig)
    name: str = "dexnet"

    def config(self) -> dict:
        return {"policy": self.name, "model": asdict(self.model)}

    def build_model(self) -> torch.nn.Module:
        return GQCNN(self.model)

    def batch(self, images: list[TrainingImage], rng: np.random.Generator | None) -> tuple[torch.Tensor, dict]:
        crops, heights, labels = [], [], []
        for im in images:
            rects = [r for r, _ in im.candidates]
            c, h = grasp_inputs(im.depth, rects)
            crops.append(c)
            heights.append(h)
            labels.append(np.array([ok for _, ok in im.candidates], np.float32))
        x = np.concatenate(crops) if crops else np.zeros((0, 32, 32), np.float32)
        if rng is not None and len(x):  # a parallel-jaw grasp is the same grasp mirrored either way
            flip_x = rng.random(len(x)) < 0.5
            flip_y = rng.random(len(x)) < 0.5
            x[flip_x] = x[flip_x, :, ::-1]
            x[flip_y] = x[flip_y, ::-1, :]
        return torch.from_numpy(np.ascontiguousarray(x[:, None])), {
            "height": torch.from_numpy(np.concatenate(heights)[:, None]),
            "label": torch.from_numpy(np.concatenate(labels))}

    def forward(self, model: torch.nn.Module, x: torch.Tensor, targets: dict) -> torch.Tensor:
        return model(x, targets["height"])

    def loss(self, out: torch.Tensor, targets: dict) -> tuple[torch.Tensor, dict[str, float]]:
        loss = F.binary_cross_entropy_with_logits(out, targets["label"])
        return loss, {"bce": float(loss.detach())}

    def validate(self, model: torch.nn.Module, images: list[TrainingImage], device: torch.device) -> dict[str, float]:
        scores, labels, losses = [], [], []
        for start in range(0, len(images), 10):
            x, t = self.batch(images[start:start + 10], None)
            if not len(x):
                continue
            t = {k: v.to(device) for k, v in t.items()}
            out = self.forward(model, x.to(device), t)
            losses.append(float(self.loss(out, t)[0]) * len(x))
            scores.append(torch.sigmoid(out).cpu().numpy())
            labels.append(t["label"].cpu().numpy())
        s, y = np.concatenate(scores), np.concatenate(labels)
        auc = float(roc_auc_score(y, s)) if 0 < y.sum() < len(y) else 0.5
        return {"val_loss": sum(losses) / max(1, len(y)), "val_auc": auc, "score": auc}


def make_task(options: dict[str, str]) -> DexNetTask:
    """`bench train dexnet --model-opt channels=16 --model-opt hidden=128`."""
    fields = GQConfig.__dataclass_fields__
    unknown = [k for k in options if k not in fields]
    if unknown:
        raise ValueError(f"unknown model option {', '.join(unknown)} (known: {', '.join(fields)})")
    return DexNetTask(model=GQConfig(**{k: int(v) for k, v in options.items()}))


def split_auc(weights: str, data: str, split: str = "test") -> dict:
    """ROC AUC of a trained scorer on one split's labelled candidates:
    `python -m policies.dexnet.train WEIGHTS DATA [--split test]`."""
    from pathlib import Path

    from policies.training.data import load_images, read_splits
    from policies.training.weights import load_state, read_config

    folder = Path(weights)
    task = DexNetTask(model=GQConfig(**read_config(folder)["model"]))
    model = task.build_model()
    load_state(folder, model)
    model.eval()
    images = load_images(Path(data), split, read_splits(Path(data)), show_progress=False)
    with torch.no_grad():
        figures = task.validate(model, images, torch.device("cpu"))
    n = sum(len(im.candidates) for im in images)
    positives = sum(ok for im in images for _, ok in im.candidates)
    return {"split": split, "images": len(images), "candidates": n, "positives": positives,
            "auc": round(figures["val_auc"], 4), "bce": round(figures["val_loss"], 4)}


if __name__ == "__main__":
    import argparse
    import json

    parser = argparse.ArgumentParser(description="ROC AUC of a Dex-Net scorer on a data set's split")
    parser.add_argument("weights")
    parser.add_argument("data")
    parser.add_argument("--split", default="test")
    a = parser.parse_args()
    print(json.dumps(split_auc(a.weights, a.data, a.split), indent=1))
