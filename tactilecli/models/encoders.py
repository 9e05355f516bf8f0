"""Per-window encoders: a PANN-style CNN for the vibrotactile log-mel, MLPs for force and velocity.

After Kong et al., "PANNs" (Cnn6): blocks of 5x5 convolution, normalisation, ReLU and 2x2
average pooling; the feature map is averaged over frequency, then reduced over time by max + mean
(as PANN does), and projected to a ``d_token`` token with a ReLU.

Departures: one input channel per microphone (PANN takes one mono channel); PANN's ``bn0`` over
mel bins is replaced by the dataset's global mel normalisation (``stats.json``); ``norm='group'``
(GroupNorm with one group, i.e. per-sample layer norm over C,H,W) is offered because it makes a
window's token independent of the other windows in the batch, which the no-grad encoding of
dropped tokens needs; no dropout.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["BandEncoder", "Cnn6Encoder", "ConvBlock", "SeriesEncoder"]


class _Bias(nn.Module):
    """Learned per-channel bias (N, C, H, W) -> same; the ``norm='none'`` block's stand-in."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.bias = nn.Parameter(torch.zeros(c))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.bias.view(1, -1, 1, 1)


class ConvBlock(nn.Module):
    """conv k x k -> norm -> ReLU -> 2x2 average pool. (N, C_in, H, W) -> (N, C_out, H/2, W/2)."""

    def __init__(self, c_in: int, c_out: int, *, kernel: int, norm: str) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, kernel, padding=kernel // 2, bias=False)
        self.norm: nn.Module
        if norm == "batch":
            self.norm = nn.BatchNorm2d(c_out)
        elif norm == "group":
            self.norm = nn.GroupNorm(1, c_out)
        else:  # "none": a per-channel bias only, so a window's level (band energy) is not normalised away
            self.norm = _Bias(c_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.avg_pool2d(F.relu(self.norm(self.conv(x))), 2)


class Cnn6Encoder(nn.Module):
    """Log-mel window (N, n_mics, n_mels, n_frames) -> token (N, d_token): the representation's
    vibrotactile encoder (``model.vibro_encoder: cnn``).

    PANN's Cnn6 pattern: one k x k convolution per block with a selectable norm (``batch``,
    ``group`` or ``none``: the no-grad path needs a per-sample one), no input BatchNorm (the
    dataset's statistics standardise the mel), default init. A different model from the policy's
    :class:`tactilecli.policy.act.backbone.Cnn14Encoder` (two 3x3 conv-BN-ReLU per block, an input
    BatchNorm over microphones, Kaiming init), hence the two names.
    """

    def __init__(self, *, n_mics: int, widths: tuple[int, ...], kernel: int, norm: str, d_token: int) -> None:
        super().__init__()
        blocks: list[nn.Module] = []
        c = n_mics
        for w in widths:
            blocks.append(ConvBlock(c, w, kernel=kernel, norm=norm))
            c = w
        self.blocks = nn.Sequential(*blocks)
        self.fc = nn.Linear(c, d_token)

    def forward(self, mel: torch.Tensor) -> torch.Tensor:
        x = self.blocks(mel)  # (N, C, F', T')
        x = x.mean(dim=2)  # over frequency -> (N, C, T')
        x = x.amax(dim=2) + x.mean(dim=2)  # over time (PANN) -> (N, C)
        return F.relu(self.fc(x))


class BandEncoder(nn.Module):
    """Log-mel window (N, n_mics, n_mels, n_frames) -> token (N, d_token), without convolutions.

    Each mel band of each microphone is reduced over the window's frames by max (the transient
    peaks of taps and impacts) and mean (the sustained rattle, slosh and friction); the
    2 * n_mics * n_mels statistics go through an MLP (hidden-d_token, ReLU). A CPU-budget
    departure from the paper's PANN CNN: on the small benchmark the CNN does not learn in the
    cpu preset's ~150 optimiser steps, while these statistics are linearly decodable
    (docs/results.md).
    """

    def __init__(self, *, n_mics: int, n_mels: int, hidden: int, d_token: int) -> None:
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(2 * n_mics * n_mels, hidden), nn.ReLU(), nn.Linear(hidden, d_token), nn.ReLU())

    def forward(self, mel: torch.Tensor) -> torch.Tensor:
        stats = torch.cat([mel.amax(dim=3), mel.mean(dim=3)], dim=1)  # (N, 2 * n_mics, n_mels)
        return self.mlp(stats.flatten(1))


class SeriesEncoder(nn.Module):
    """Force (N, 50, 6) or velocity (N, 50, 3) window -> token (N, d_token).

    The MLP (d_in-hidden-d_token, the paper's 6-256-256 / 3-256-256) is applied to each 100 Hz
    sample; the 50 per-sample features are reduced over time by max + mean, like the CNN.
    """

    def __init__(self, *, d_in: int, hidden: int, d_token: int) -> None:
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(d_in, hidden), nn.ReLU(), nn.Linear(hidden, d_token), nn.ReLU())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.mlp(x)  # (N, S, d_token)
        return h.amax(dim=1) + h.mean(dim=1)
