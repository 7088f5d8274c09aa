"""The `bench train` task shared by GG-CNN and GR-ConvNet: paint the four maps from the
augmented rectangles, MSE (GG-CNN) or smooth L1 (GR-ConvNet) on each map, and the rectangle
metric of the top-ranked grasp on the validation images."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np
import torch
from torch.nn import functional as F

from bench.grasp import Rectangle
from bench.metrics.rect import rect_correct
from policies.rectangle.maps import RectDecodeConfig, decode_rect_maps, paint_rect_maps
from policies.rectangle.nets import MAP_NAMES, RectNetConfig, build_rectnet
from policies.training.data import TrainingImage
from policies.training.views import AugmentConfig, apply_points, invert, network_input, scale_of, view_matrix


def transform_rect(r: Rectangle, M: np.ndarray) -> Rectangle:
    """A rectangle through a view: its fingertips move with the image, the jaw scales."""
    dd = r.to_double_dot()
    p1, p2 = apply_points(M, np.array([dd.p1, dd.p2]))
    s = scale_of(M)
    from bench.grasp import DoubleDot

    out = DoubleDot(tuple(p1), tuple(p2)).to_rectangle(jaw=r.jaw * s)
    return replace(out, score=r.score)


@dataclass(frozen=True)
class RectMapTask:
    model: RectNetConfig = field(default_factory=RectNetConfig)
    decode: RectDecodeConfig = field(default_factory=RectDecodeConfig)
    # Zoom up to 1.3x either way: the closed loop's wrist camera sees objects up to ~1.5x larger.
    augment: AugmentConfig = field(default_factory=lambda: AugmentConfig(scale=0.3))
    loss_kind: str = "mse"  # mse (GG-CNN) | smooth_l1 (GR-ConvNet)
    # Which pixels train the width map: "all" as both papers (unlabelled pixels pull towards 0),
    # or "labelled" (only where quality is 1). See width_loss_region() for why.
    width_loss: str = "all"
    name: str = "ggcnn"

    def config(self) -> dict:
        return {"policy": self.name, "model": asdict(self.model), "decode": asdict(self.decode),
                "augment": asdict(self.augment), "loss": self.loss_kind, "width_loss": self.width_loss}

    def build_model(self) -> torch.nn.Module:
        return build_rectnet(self.model)

    def sample(self, image: TrainingImage, rng: np.random.Generator | None) -> tuple[np.ndarray, dict]:
        size = self.model.input_size
        aug = self.augment if rng is not None else None
        M = view_matrix(image.depth.shape, size, rng, aug)
        x = network_input(image.rgb, image.depth, M, size, self.model.input_mode, rng, aug)
        maps = paint_rect_maps([transform_rect(r, M) for r in image.rects], (size, size))
        return x, maps

    def batch(self, images: list[TrainingImage], rng: np.random.Generator | None) -> tuple[torch.Tensor, dict]:
        xs, ms = zip(*(self.sample(im, rng) for im in images))
        return torch.from_numpy(np.stack(xs)), {k: torch.from_numpy(np.stack([m[k] for m in ms])) for k in MAP_NAMES}

    def loss(self, out: dict, targets: dict) -> tuple[torch.Tensor, dict[str, float]]:
        fn = F.mse_loss if self.loss_kind == "mse" else F.smooth_l1_loss
        parts = {k: fn(out[k][:, 0], targets[k]) for k in MAP_NAMES}
        if self.width_loss == "labelled":
            parts["width"] = width_loss_region(fn, out["width"][:, 0], targets["width"], targets["quality"])
        return sum(parts.values()), {k: float(v.detach()) for k, v in parts.items()}

    def validate(self, model: torch.nn.Module, images: list[TrainingImage], device: torch.device) -> dict[str, float]:
        losses, correct = [], 0
        size = self.model.input_size
        for start in range(0, len(images), 8):
            chunk = images[start:start + 8]
            x, targets = self.batch(chunk, None)
            out = model(x.to(device))
            losses.append(float(self.loss(out, {k: v.to(device) for k, v in targets.items()})[0]) * len(chunk))
            for b, image in enumerate(chunk):
                maps = {k: out[k][b, 0].cpu().numpy() for k in MAP_NAMES}
                rects = decode_rect_maps(maps["quality"], maps["cos2"], maps["sin2"], maps["width"], 1.0, self.decode)
                if not rects or not image.rects:
                    continue
                Minv = invert(view_matrix(image.depth.shape, size))
                correct += rect_correct(transform_rect(rects[0], Minv), image.rects, match_jaw=True)
        n = max(1, len(images))
        return {"val_loss": sum(losses) / n, "val_rect_accuracy": correct / n, "score": correct / n}


def width_loss_region(fn, pred: torch.Tensor, target: torch.Tensor, quality: torch.Tensor) -> torch.Tensor:
    """The width loss over labelled pixels only, averaged per labelled pixel.

    Why: over all pixels the loss is dominated by the zero width of the unlabelled background,
    and a small network learns "zero outside, about the mean width inside a grasp". GG-CNN
    trained that way for 10 epochs here decoded 35-36 px for most grasps whatever the object
    (correlation with the nearest labelled opening on the validation images: -0.4), and most
    of its trials failed as collisions of fingers set too narrow for wide objects. Background
    widths are never decoded, so they need no target.
    """
    mask = (quality > 0).to(pred.dtype)
    per_pixel = fn(pred, target, reduction="none")
    return (per_pixel * mask).sum() / mask.sum().clamp(min=1.0)


TASK_OPTIONS = ("width_loss",)
WIDTH_LOSSES = ("all", "labelled")


def _typed(options: dict[str, str]) -> dict:
    fields = RectNetConfig.__dataclass_fields__
    unknown = [k for k in options if k not in fields]
    if unknown:
        known = ", ".join([*fields, *TASK_OPTIONS])
        raise ValueError(f"unknown model option {', '.join(unknown)} (known: {known})")
    default = RectNetConfig()
    return {k: type(getattr(default, k))(v) for k, v in options.items()}


def _make_task(name: str, defaults: dict, loss_kind: str, options: dict[str, str]) -> RectMapTask:
    model_opts = {k: v for k, v in options.items() if k not in TASK_OPTIONS}
    width_loss = options.get("width_loss", "all")
    if width_loss not in WIDTH_LOSSES:
        raise ValueError(f"width_loss must be one of {', '.join(WIDTH_LOSSES)}, got {width_loss!r}")
    cfg = RectNetConfig(**{**defaults, **_typed(model_opts)})
    build_rectnet(cfg)
    return RectMapTask(model=cfg, loss_kind=loss_kind, width_loss=width_loss, name=name)


def make_ggcnn_task(options: dict[str, str]) -> RectMapTask:
    """GG-CNN: depth only, 300 px, MSE."""
    return _make_task("ggcnn", {"arch": "ggcnn", "input_mode": "depth", "input_size": 300, "channels": 32},
                      "mse", options)


def make_grconvnet_task(options: dict[str, str]) -> RectMapTask:
    """GR-ConvNet: RGB-D, 224 px, smooth L1."""
    return _make_task("grconvnet", {"arch": "grconvnet", "input_mode": "rgbd", "input_size": 224, "channels": 32},
                      "smooth_l1", options)
