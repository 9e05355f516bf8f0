"""Encoders trained from scratch: a small ResNet for images and a PANN-style CNN for log-mels.

No pretrained weights can be fetched here (and PyPI's torchvision does not import beside the
local torch), so both are written out and initialised with Kaiming normal weights.

- :class:`ResNet`: stem conv 7x7/2 + max-pool 3x3/2, then stages of BasicBlocks (He et al.
  2016); the first block of each stage after the first strides by 2, so the output stride is
  4 * 2**(n_stages - 1) (32 for four stages). Input (B, 3, H, W) in [0, 1]; output
  (B, widths[-1], H/32, W/32). ``widths=(64, 128, 256, 512), blocks=(2, 2, 2, 2), stem=64`` is
  ResNet18 without its classifier.
- :class:`Cnn14Encoder`: the CNN14 pattern of PANNs (Kong et al. 2020): blocks of two 3x3
  conv-BN-ReLU with 2x2 average pooling, then mean over frequency and max + mean over time,
  and a linear projection to ``D_vibro``. Input (B, n_mics, 64, 139) log-mel in dB
  (standardised by the caller); output (B, D_vibro).
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["Cnn14Encoder", "ResNet"]


class BasicBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.relu = nn.ReLU(inplace=True)
        self.down: nn.Module | None = None
        if stride != 1 or c_in != c_out:
            self.down = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride=stride, bias=False), nn.BatchNorm2d(c_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.down is None else self.down(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet(nn.Module):
    """A from-scratch ResNet feature extractor (no pooling head). Shapes in the module docstring."""

    def __init__(self, widths: tuple[int, ...], blocks: tuple[int, ...], stem: int) -> None:
        super().__init__()
        self.stem = nn.Sequential(
            nn.Conv2d(3, stem, 7, stride=2, padding=3, bias=False),
            nn.BatchNorm2d(stem),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(3, stride=2, padding=1),
        )
        layers: list[nn.Module] = []
        c_in = stem
        for i, (width, n_blocks) in enumerate(zip(widths, blocks, strict=True)):
            for j in range(n_blocks):
                layers.append(BasicBlock(c_in, width, stride=2 if (i > 0 and j == 0) else 1))
                c_in = width
        self.layers = nn.Sequential(*layers)
        self.out_channels = c_in
        self.n_strided = len(widths) - 1
        self.stride = 4 * 2**self.n_strided
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
        for m in self.modules():  # zero-init the last BN of each block: each block starts as identity
            if isinstance(m, BasicBlock):
                nn.init.zeros_(m.bn2.weight)

    def feature_shape(self, height: int, width: int) -> tuple[int, int]:
        """Spatial size (h, w) of the output map for an (height, width) input."""
        h, w = height, width
        for _ in range(2 + self.n_strided):  # stem conv /2, max-pool /2, one /2 per later stage
            h, w = (h + 1) // 2, (w + 1) // 2
        return h, w

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(self.stem(x))


class _ConvBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
            nn.Conv2d(c_out, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.avg_pool2d(self.net(x), 2, ceil_mode=True)


class Cnn14Encoder(nn.Module):
    """PANN-style log-mel encoder, (B, n_mics, F, T) -> (B, out_dim): the policy's vibrotactile token.

    PANN's Cnn14 pattern (two 3x3 conv-BN-ReLU per block, an input BatchNorm over the
    microphones, Kaiming init). A different model from the representation's
    :class:`tactilecli.models.encoders.Cnn6Encoder` (one k x k conv per block, a selectable
    per-sample norm for its no-grad path, no input norm), hence the two names.
    """

    def __init__(self, n_mics: int, widths: tuple[int, ...], out_dim: int) -> None:
        super().__init__()
        self.bn0 = nn.BatchNorm2d(n_mics)
        blocks: list[nn.Module] = []
        c_in = n_mics
        for width in widths:
            blocks.append(_ConvBlock(c_in, width))
            c_in = width
        self.blocks = nn.Sequential(*blocks)
        self.fc = nn.Linear(c_in, out_dim)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, mel: torch.Tensor) -> torch.Tensor:
        if self.training:  # channels-last: oneDNN's NHWC convolutions and their backward, faster
            # on a training batch; at batch 1 the default layout's direct kernels are faster
            # (benchmarks/bench_policy.py --mel-cnn)
            mel = mel.contiguous(memory_format=torch.channels_last)
        x = self.blocks(self.bn0(mel))  # (B, C, F', T')
        x = x.mean(dim=2)  # mean over frequency -> (B, C, T')
        x = x.amax(dim=2) + x.mean(dim=2)  # PANN: max + mean over time -> (B, C)
        return torch.relu(self.fc(x))
