"""A GQ-CNN-like grasp-quality network (Mahler et al. 2017): a convolutional stack over the
aligned 32 x 32 depth crop, a small fully connected branch for the grasp's height above the
support, merged into fully connected layers that output one logit: the probability that the
grasp succeeds. Small enough to train on 2 CPU cores in minutes."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

DEPTH_SCALE_M = 0.05  # crop depths (metres, relative to the grasp) are divided by this


@dataclass(frozen=True)
class GQConfig:
    channels: int = 16
    hidden: int = 128

    def to_dict(self) -> dict:
        return asdict(self)


class GQCNN(nn.Module):
    def __init__(self, cfg: GQConfig) -> None:
        super().__init__()
        c = cfg.channels
        self.image = nn.Sequential(
            nn.Conv2d(1, c, 5, padding=2), nn.ReLU(inplace=True), nn.Conv2d(c, c, 5, padding=2), nn.ReLU(inplace=True),
            nn.MaxPool2d(2),
            nn.Conv2d(c, 2 * c, 3, padding=1), nn.ReLU(inplace=True), nn.Conv2d(2 * c, 2 * c, 3, padding=1),
            nn.ReLU(inplace=True), nn.MaxPool2d(2), nn.Flatten(), nn.Linear(2 * c * 8 * 8, cfg.hidden),
            nn.ReLU(inplace=True))
        self.pose = nn.Sequential(nn.Linear(1, 16), nn.ReLU(inplace=True))
        self.head = nn.Sequential(nn.Linear(cfg.hidden + 16, cfg.hidden), nn.ReLU(inplace=True), nn.Linear(cfg.hidden, 1))

    def forward(self, crops: torch.Tensor, height: torch.Tensor) -> torch.Tensor:
        """crops (N, 1, 32, 32) in metres relative to the grasp depth; height (N, 1) metres
        of the fingertips above the support. Returns logits (N,)."""
        f = torch.cat([self.image(crops / DEPTH_SCALE_M), self.pose(height / DEPTH_SCALE_M)], dim=1)
        return self.head(f)[:, 0]
