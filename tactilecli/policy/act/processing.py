"""Pre- and post-processing for the ACT policy: scaling, image conversion, augmentation.

Appendix E: inputs and outputs are scaled to [-1, 1] (min/max of the training split), images
to [0, 1]; the log-mel window is standardised with the training split's mean and std. Training
augmentation: colour jitter, shifts of up to 4 px (rotations optional) and Gaussian noise on images; Gaussian noise on
proprioception and object positions; stripe dropping (time and frequency) on the spectrogram, and
(opt-in, ours) dropping a sample's whole window.
Every random draw comes from an explicit ``torch.Generator`` so that a run is reproducible
and a resumed run repeats the same draws.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from tactilecli.features.normalizer import Normalizer
from tactilecli.policy.act.configuration import PolicyTrainConfig
from tactilecli.policy.act.keys import (
    ACTION,
    ACTION_IS_PAD,
    CAMERAS,
    CONTEXT,
    EXT,
    MEL,
    OBJECT_REL,
    OBJECT_XYZ,
    QPOS,
    REL_SCALE_M,
    TCP,
    WRIST,
)

__all__ = ["Normalizer", "augment_batch", "images_to_tensor", "make_batch"]


def images_to_tensor(images: np.ndarray) -> torch.Tensor:
    """uint8 (B, H, W, 3) -> float32 (B, 3, H, W) in [0, 1]."""
    t = torch.from_numpy(np.ascontiguousarray(images))
    return t.permute(0, 3, 1, 2).float().div_(255.0)


def make_batch(raw: dict[str, np.ndarray], contexts: np.ndarray, xyz: np.ndarray, norm: Normalizer,
               device: torch.device | None = None) -> dict[str, torch.Tensor]:
    """Raw arrays -> model tensors (scaled to [-1, 1], images to [0, 1]), for training and rollouts.

    ``raw`` holds ``qpos`` (B, 8) and whichever of ``ext``/``wrist`` (B, H, W, 3) uint8, ``mel``
    (B, mics, bins, frames), ``tcp`` (B, 9), ``action``/``action_is_pad`` (B, chunk, 8) / (B, chunk)
    the observation has (:meth:`~tactilecli.policy.data.DemoSampler.gather` gives them);
    ``contexts`` (B, context_dim) and ``xyz`` (B, 3, metres) are the objects'.
    """
    batch = {
        QPOS: torch.from_numpy(norm.scale(QPOS, raw[QPOS])),
        OBJECT_XYZ: torch.from_numpy(norm.scale(OBJECT_XYZ, xyz)),
        CONTEXT: torch.from_numpy(np.array(contexts, np.float32)),  # a copy: the context may be a read-only view
    }
    if EXT in raw:
        batch[EXT] = images_to_tensor(raw[EXT])
        batch[WRIST] = images_to_tensor(raw[WRIST])
    if MEL in raw:
        batch[MEL] = torch.from_numpy(norm.scale_mel(raw[MEL]))
    if TCP in raw:
        batch[TCP] = torch.from_numpy(norm.scale(TCP, raw[TCP]))
        rel = (np.asarray(xyz, np.float32) - np.asarray(raw[TCP], np.float32)[:, :3]) / REL_SCALE_M
        batch[OBJECT_REL] = torch.from_numpy(np.ascontiguousarray(rel, np.float32))
    if ACTION in raw:
        batch[ACTION] = torch.from_numpy(norm.scale(ACTION, raw[ACTION]))
        batch[ACTION_IS_PAD] = torch.from_numpy(np.asarray(raw[ACTION_IS_PAD], bool))
    return batch if device is None else {k: v.to(device) for k, v in batch.items()}


def _uniform(g: torch.Generator, n: int, lo: float, hi: float) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(n, generator=g)


def _jitter(img: torch.Tensor, amount: float, g: torch.Generator) -> torch.Tensor:
    """Brightness, contrast and saturation factors in [1 - amount, 1 + amount]; (B, 3, H, W)."""
    b = img.shape[0]
    bright = _uniform(g, b, 1 - amount, 1 + amount).view(b, 1, 1, 1)
    contrast = _uniform(g, b, 1 - amount, 1 + amount).view(b, 1, 1, 1)
    sat = _uniform(g, b, 1 - amount, 1 + amount).view(b, 1, 1, 1)
    img = img * bright
    mean = img.mean(dim=(1, 2, 3), keepdim=True)
    img = (img - mean) * contrast + mean
    gray = (0.299 * img[:, 0:1] + 0.587 * img[:, 1:2] + 0.114 * img[:, 2:3])
    img = (img - gray) * sat + gray
    return img.clamp_(0.0, 1.0)


def _rotate(img: torch.Tensor, max_deg: float, g: torch.Generator) -> torch.Tensor:
    """Rotate each image by a random angle in [-max_deg, max_deg] about its centre."""
    b = img.shape[0]
    theta = _uniform(g, b, -max_deg, max_deg) * math.pi / 180.0
    cos, sin = torch.cos(theta), torch.sin(theta)
    zeros = torch.zeros_like(cos)
    mat = torch.stack([torch.stack([cos, -sin, zeros], 1), torch.stack([sin, cos, zeros], 1)], 1)
    grid = F.affine_grid(mat, list(img.shape), align_corners=False)
    return F.grid_sample(img, grid, mode="bilinear", padding_mode="border", align_corners=False)


def _shift(img: torch.Tensor, max_px: int, g: torch.Generator) -> torch.Tensor:
    """Translate each image by a random integer offset in [-max_px, max_px] per axis (replicated border)."""
    b, _, h, w = img.shape
    offsets = torch.randint(-max_px, max_px + 1, (b, 2), generator=g)
    padded = F.pad(img, (max_px, max_px, max_px, max_px), mode="replicate")
    out = torch.empty_like(img)
    for k in range(b):
        dy, dx = int(offsets[k, 0]) + max_px, int(offsets[k, 1]) + max_px
        out[k] = padded[k, :, dy:dy + h, dx:dx + w]
    return out


def _drop_stripes(mel: torch.Tensor, n: int, width: int, g: torch.Generator) -> torch.Tensor:
    """Set ``n`` random time stripes and ``n`` frequency stripes (each up to ``width``) to 0 (the mean)."""
    b, _, n_f, n_t = mel.shape
    mel = mel.clone()
    for axis, size in ((2, n_f), (3, n_t)):
        widths = torch.randint(0, width + 1, (b, n), generator=g)
        starts = (torch.rand(b, n, generator=g) * (size - widths).clamp_min(0)).long()
        idx = torch.arange(size)
        mask = ((idx[None, None] >= starts[..., None]) & (idx[None, None] < (starts + widths)[..., None])).any(1)
        if axis == 2:
            mel.masked_fill_(mask[:, None, :, None], 0.0)
        else:
            mel.masked_fill_(mask[:, None, None, :], 0.0)
    return mel


def augment_batch(batch: dict[str, torch.Tensor], cfg: PolicyTrainConfig, g: torch.Generator) -> dict[str, torch.Tensor]:
    """Apply the training augmentations in place of the batch's observation tensors."""
    if not cfg.augment:
        return batch
    out = dict(batch)
    for key in CAMERAS:
        if key not in out:
            continue  # the state observation has no cameras
        img = out[key]
        if cfg.color_jitter > 0:
            img = _jitter(img, cfg.color_jitter, g)
        if cfg.shift_px > 0:
            img = _shift(img, cfg.shift_px, g)
        if cfg.rotation_deg > 0:
            img = _rotate(img, cfg.rotation_deg, g)
        if cfg.image_noise_std > 0:
            img = (img + torch.randn(img.shape, generator=g) * cfg.image_noise_std).clamp_(0.0, 1.0)
        out[key] = img
    if cfg.qpos_noise_std > 0:
        out[QPOS] = out[QPOS] + torch.randn(out[QPOS].shape, generator=g) * cfg.qpos_noise_std
        if TCP in out:
            out[TCP] = out[TCP] + torch.randn(out[TCP].shape, generator=g) * cfg.qpos_noise_std
    if OBJECT_XYZ in out and cfg.position_noise_std > 0:
        out[OBJECT_XYZ] = out[OBJECT_XYZ] + torch.randn(out[OBJECT_XYZ].shape, generator=g) * cfg.position_noise_std
        if OBJECT_REL in out:
            out[OBJECT_REL] = out[OBJECT_REL] + torch.randn(out[OBJECT_REL].shape, generator=g) * cfg.position_noise_std
    if MEL in out and cfg.mel_stripes > 0 and cfg.mel_stripe_width > 0:
        out[MEL] = _drop_stripes(out[MEL], cfg.mel_stripes, cfg.mel_stripe_width, g)
    if MEL in out and cfg.mel_dropout > 0:
        gone = torch.rand(out[MEL].shape[0], generator=g) < cfg.mel_dropout
        out[MEL] = out[MEL].masked_fill(gone[:, None, None, None], 0.0)
    return out
