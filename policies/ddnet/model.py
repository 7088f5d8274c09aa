"""DD-Net's network: an encoder (hourglass, as in the paper, or a ResNet-style option), a
fingertip branch (heatmap, offset, orientation) and a centre branch (heatmap, offset), all at
output stride 4. Randomly initialised. The defaults are small enough to train on 2 CPU cores;
`channels` and `depth` select larger variants."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

INPUT_CHANNELS = {"rgbd": 4, "rgd": 3, "depth": 1}
STRIDE = 4
HEAT_PRIOR_BIAS = -2.19  # CenterNet's initial heatmap bias: sigmoid(-2.19) = 0.1, so training starts stable


@dataclass(frozen=True)
class ModelConfig:
    backbone: str = "hourglass"  # hourglass | resnet
    input_mode: str = "rgd"  # rgbd | rgd (the paper's choice for Jacquard) | depth
    input_size: int = 224  # the observation is resized to input_size x input_size
    channels: int = 48
    depth: int = 3  # hourglass recursion depth (each level halves the resolution)

    def to_dict(self) -> dict:
        return asdict(self)


class Residual(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.skip = (nn.Identity() if cin == cout and stride == 1 else
                     nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        return F.relu(self.bn2(self.conv2(y)) + self.skip(x))


class Hourglass(nn.Module):
    """Newell et al.'s recursive hourglass: a skip branch at this resolution plus a branch
    that pools, recurses and upsamples; their sum keeps local and global cues."""

    def __init__(self, depth: int, ch: int) -> None:
        super().__init__()
        self.skip = Residual(ch, ch)
        self.down = Residual(ch, ch, stride=2)
        self.inner = Hourglass(depth - 1, ch) if depth > 1 else Residual(ch, ch)
        self.up = Residual(ch, ch)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        low = self.up(self.inner(self.down(x)))
        return self.skip(x) + F.interpolate(low, size=x.shape[-2:], mode="nearest")


class ResNetEncoder(nn.Module):
    """ResNet-style option: residual stages down to stride 16, then upsampling with lateral
    connections back to stride 4 (a small feature pyramid)."""

    def __init__(self, ch: int) -> None:
        super().__init__()
        self.s4 = nn.Sequential(Residual(ch, ch), Residual(ch, ch))
        self.s8 = nn.Sequential(Residual(ch, 2 * ch, 2), Residual(2 * ch, 2 * ch))
        self.s16 = nn.Sequential(Residual(2 * ch, 4 * ch, 2), Residual(4 * ch, 4 * ch))
        self.lat8 = nn.Conv2d(4 * ch, 2 * ch, 1)
        self.lat4 = nn.Conv2d(2 * ch, ch, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        c4 = self.s4(x)
        c8 = self.s8(c4)
        c16 = self.s16(c8)
        p8 = c8 + F.interpolate(self.lat8(c16), size=c8.shape[-2:], mode="nearest")
        return c4 + F.interpolate(self.lat4(p8), size=c4.shape[-2:], mode="nearest")


def _head(ch: int, out: int, heat: bool = False) -> nn.Sequential:
    head = nn.Sequential(nn.Conv2d(ch, ch, 3, 1, 1), nn.ReLU(inplace=True), nn.Conv2d(ch, out, 1))
    if heat:
        nn.init.constant_(head[-1].bias, HEAT_PRIOR_BIAS)
    return head


class DDNetModel(nn.Module):
    """Outputs, each (B, C, H/4, W/4): tip_heat (logits, 1), tip_offset (2), tip_orient
    (cos, sin: 2), centre_heat (logits, 1), centre_offset (2)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        if cfg.backbone not in ("hourglass", "resnet"):
            raise ValueError(f"unknown backbone {cfg.backbone!r} (hourglass or resnet)")
        if cfg.input_mode not in INPUT_CHANNELS:
            raise ValueError(f"unknown input mode {cfg.input_mode!r} ({', '.join(INPUT_CHANNELS)})")
        self.cfg = cfg
        ch = cfg.channels
        self.stem = nn.Sequential(nn.Conv2d(INPUT_CHANNELS[cfg.input_mode], ch // 2, 7, 2, 3, bias=False),
                                  nn.BatchNorm2d(ch // 2), nn.ReLU(inplace=True), Residual(ch // 2, ch, stride=2))
        self.encoder = Hourglass(cfg.depth, ch) if cfg.backbone == "hourglass" else ResNetEncoder(ch)
        self.tip_heat = _head(ch, 1, heat=True)
        self.tip_offset = _head(ch, 2)
        self.tip_orient = _head(ch, 2)
        self.centre_heat = _head(ch, 1, heat=True)
        self.centre_offset = _head(ch, 2)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        f = self.encoder(self.stem(x))
        return {"tip_heat": self.tip_heat(f), "tip_offset": self.tip_offset(f), "tip_orient": self.tip_orient(f),
                "centre_heat": self.centre_heat(f), "centre_offset": self.centre_offset(f)}
