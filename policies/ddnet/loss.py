"""DD-Net's loss: CornerNet/CenterNet focal loss on both heatmaps (alpha 2, beta 4,
normalised by the number of positives) plus smooth L1 on the offsets and orientations at
the labelled cells (normalised by their number). L = sum of the six terms, as in the paper.
An option outside the paper weighs the fingertip map's negatives up where failed grasps put
their fingertips (ddnet_loss's negative_weight)."""

from __future__ import annotations

import torch
from torch.nn import functional as F

ALPHA = 2.0
BETA = 4.0


def focal_loss(logits: torch.Tensor, target: torch.Tensor, alpha: float = ALPHA, beta: float = BETA,
               hard_negatives: torch.Tensor | None = None, negative_weight: float = 0.0) -> torch.Tensor:
    """Positives are target == 1; elsewhere the penalty is reduced by (1 - target)^beta, and
    raised by 1 + negative_weight * hard_negatives (in [0, 1]: where failed grasps' fingertips are)."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target.eq(1).float()
    neg = 1.0 - pos
    if hard_negatives is not None and negative_weight > 0:
        neg = neg * (1.0 + negative_weight * hard_negatives)
    pos_loss = torch.log(p) * (1 - p) ** alpha * pos
    neg_loss = torch.log(1 - p) * p ** alpha * (1 - target) ** beta * neg
    num_pos = pos.sum()
    return -(pos_loss.sum() + neg_loss.sum()) / num_pos.clamp(min=1.0)


def masked_smooth_l1(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """pred, target (B, C, H, W); mask (B, H, W): the mean over labelled cells (summed over C)."""
    m = mask.unsqueeze(1).expand_as(pred)
    loss = F.smooth_l1_loss(pred * m, target * m, reduction="sum")
    return loss / mask.sum().clamp(min=1.0)


def ddnet_loss(out: dict[str, torch.Tensor], t: dict[str, torch.Tensor],
               negative_weight: float = 0.0) -> tuple[torch.Tensor, dict[str, float]]:
    """`negative_weight` > 0 (not in the paper; `--model-opt negative_weight=W`): the fingertip map's
    negatives weigh 1 + W at the fingertips of labelled candidates that failed (t["tip_negative"])."""
    parts = {
        "tip_det": focal_loss(out["tip_heat"][:, 0], t["tip_heat"], hard_negatives=t.get("tip_negative"),
                              negative_weight=negative_weight),
        "centre_det": focal_loss(out["centre_heat"][:, 0], t["centre_heat"]),
        "tip_off": masked_smooth_l1(out["tip_offset"], t["tip_offset"], t["tip_mask"]),
        "centre_off": masked_smooth_l1(out["centre_offset"], t["centre_offset"], t["centre_mask"]),
        "orient": masked_smooth_l1(out["tip_orient"], t["tip_orient"], t["tip_mask"]),
    }
    total = sum(parts.values())
    return total, {k: float(v.detach()) for k, v in parts.items()}
