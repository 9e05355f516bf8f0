"""Losses: triplet loss per property axis against text anchors (the paper), and cross-entropy
for the CE baseline.

Triplet (Appendix A): for every axis and every class ``c`` present in the batch, the text anchor
``t_c`` is the anchor, trials of class ``c`` are positives and trials of other classes negatives;
``max(0, d(t_c, p) - d(t_c, n) + margin)`` with cosine distance ``d = 1 - cos``, averaged over all
(p, n) pairs of the batch ("batch-all") and summed over the four axes.

``object_anchored=True`` adds the mirror term that decoding uses directly: each trial is the
anchor, its class's text embedding the positive, every other class's text embedding of that axis
a negative. Off in the paper preset.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from tactilecli.labels import AXES

__all__ = ["ce_loss", "triplet_loss"]


def _axis_triplet(emb: torch.Tensor, anchors: torch.Tensor, y: torch.Tensor, margin: float) -> torch.Tensor:
    """emb (B, D) unit, anchors (C, D) unit, y (B,) long -> scalar."""
    cos = anchors @ emb.T  # (C, B)
    d = 1.0 - cos
    pos = F.one_hot(y, anchors.shape[0]).T.bool()  # (C, B): trial b is a positive of class c
    # (C, P, N): d(t_c, p) - d(t_c, n) + margin over positives p and negatives n of c
    diff = d.unsqueeze(2) - d.unsqueeze(1) + margin
    valid = pos.unsqueeze(2) & (~pos).unsqueeze(1)
    n = valid.sum()
    if n == 0:
        return emb.sum() * 0.0
    return (F.relu(diff) * valid).sum() / n


def _axis_object_anchored(emb: torch.Tensor, anchors: torch.Tensor, y: torch.Tensor, margin: float) -> torch.Tensor:
    d = 1.0 - emb @ anchors.T  # (B, C)
    d_pos = d.gather(1, y.unsqueeze(1))
    neg = ~F.one_hot(y, anchors.shape[0]).bool()
    return (F.relu(d_pos - d + margin) * neg).sum() / neg.sum().clamp_min(1)


def triplet_loss(
    emb: torch.Tensor,
    anchors: dict[str, torch.Tensor],
    labels: torch.Tensor,
    *,
    margin: float = 0.2,
    object_anchored: bool = False,
) -> tuple[torch.Tensor, dict[str, float]]:
    """emb (B, D) unit; anchors[axis] (C_axis, D) unit; labels (B, 4) class indices in AXES order.

    Returns (loss, {axis: loss value}).
    """
    total = emb.new_zeros(())
    parts: dict[str, float] = {}
    for i, axis in enumerate(AXES):
        term = _axis_triplet(emb, anchors[axis], labels[:, i], margin)
        if object_anchored:
            term = term + _axis_object_anchored(emb, anchors[axis], labels[:, i], margin)
        parts[axis] = float(term.detach())
        total = total + term
    return total, parts


def ce_loss(logits: dict[str, torch.Tensor], labels: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
    """Sum of per-axis cross-entropies; logits[axis] (B, C_axis), labels (B, 4)."""
    total = labels.new_zeros((), dtype=torch.float32)
    parts: dict[str, float] = {}
    for i, axis in enumerate(AXES):
        term = F.cross_entropy(logits[axis], labels[:, i])
        parts[axis] = float(term.detach())
        total = total + term
    return total, parts
