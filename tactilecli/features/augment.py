"""Training augmentations on batches (torch), as the paper's Appendix A describes.

- :func:`drop_time_segments` and :func:`drop_freq_stripes` ("randomly dropping time segments and
  spectral stripes", SpecAugment-style as in PANN's ``SpecAugmentation``): each example gets
  ``n_stripes`` stripes of random width in ``[0, max_width)`` at random positions along the
  time (frames) or frequency (mel bands) axis, set to ``fill`` (0 = the mean after normalisation);
- :func:`gaussian_noise`: ``x + sigma * N(0, 1)`` on normalised force and velocity (sigma 0.02).

All functions take a ``torch.Generator`` for reproducibility, operate on a whole batch at once
(masks are built by broadcasting, no Python loop over examples), never modify their input, and
keep dtype and device. :class:`Augment` bundles them for a training loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from tactilecli.errors import ConfigError

__all__ = ["Augment", "AugmentConfig", "drop_freq_stripes", "drop_time_segments", "gaussian_noise"]


def _stripe_mask(
    batch: int, length: int, *, max_width: int, n_stripes: int, generator: torch.Generator | None, device: torch.device
) -> torch.Tensor:
    """bool [shape=(batch, length)]: True where some stripe covers the position."""
    if max_width <= 0 or n_stripes <= 0 or length == 0:
        return torch.zeros(batch, length, dtype=torch.bool, device=device)
    width = torch.randint(0, max_width, (batch, n_stripes), generator=generator)
    start = (torch.rand(batch, n_stripes, generator=generator) * (length - width).clamp(min=0).add(1)).floor()
    start = start.long()
    pos = torch.arange(length).view(1, 1, length)
    mask = ((pos >= start.unsqueeze(-1)) & (pos < (start + width).unsqueeze(-1))).any(dim=1)
    return mask.to(device)


def _check_axes(x: torch.Tensor, name: str) -> None:
    if not isinstance(x, torch.Tensor) or x.ndim < 3:
        shape = tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__
        raise ConfigError(f"{name}: expected a tensor [batch, ..., mel bands, frames], got {shape}")


def drop_time_segments(
    mel: torch.Tensor, *, max_width: int = 8, n_stripes: int = 2, fill: float = 0.0,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Drop random frame ranges. mel: [shape=(B, ..., n_mels, T)]; same shape out."""
    _check_axes(mel, "drop_time_segments")
    b, t = mel.shape[0], mel.shape[-1]
    mask = _stripe_mask(b, t, max_width=max_width, n_stripes=n_stripes, generator=generator, device=mel.device)
    mask = mask.view(b, *([1] * (mel.ndim - 2)), t)
    return mel.masked_fill(mask, fill)


def drop_freq_stripes(
    mel: torch.Tensor, *, max_width: int = 8, n_stripes: int = 2, fill: float = 0.0,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Drop random mel-band ranges. mel: [shape=(B, ..., n_mels, T)]; same shape out."""
    _check_axes(mel, "drop_freq_stripes")
    b, f = mel.shape[0], mel.shape[-2]
    mask = _stripe_mask(b, f, max_width=max_width, n_stripes=n_stripes, generator=generator, device=mel.device)
    mask = mask.view(b, *([1] * (mel.ndim - 3)), f, 1)
    return mel.masked_fill(mask, fill)


def gaussian_noise(x: torch.Tensor, *, sigma: float = 0.02, generator: torch.Generator | None = None) -> torch.Tensor:
    """x + sigma * N(0, 1), any shape (normalised wrench/velocity [B, 50, C] in the paper)."""
    if sigma < 0:
        raise ConfigError(f"gaussian_noise sigma {sigma} (expected >= 0)")
    if sigma == 0:
        return x.clone()
    noise = torch.randn(x.shape, generator=generator, dtype=x.dtype if x.is_floating_point() else torch.float32)
    return x + sigma * noise.to(x.device)


@dataclass(frozen=True)
class AugmentConfig:
    """Defaults follow PANN's SpecAugmentation scaled to 69 frames x 64 bands, and the paper's sigma."""

    time_drop_width: int = 8
    time_stripes: int = 2
    freq_drop_width: int = 8
    freq_stripes: int = 2
    fill: float = 0.0
    noise_sigma: float = 0.02

    def __post_init__(self) -> None:
        for key in ("time_drop_width", "time_stripes", "freq_drop_width", "freq_stripes"):
            v = getattr(self, key)
            if not isinstance(v, int) or v < 0:
                raise ConfigError(f"augment {key} {v!r} (expected an integer >= 0)")
        if self.noise_sigma < 0:
            raise ConfigError(f"augment noise_sigma {self.noise_sigma} (expected >= 0)")


class Augment:
    """``aug.mel(mel)``, ``aug.vector(x)``: the paper's augmentations, seeded by ``generator``."""

    def __init__(self, config: AugmentConfig | None = None, *, generator: torch.Generator | None = None) -> None:
        self.config = config or AugmentConfig()
        self.generator = generator

    def mel(self, mel: torch.Tensor) -> torch.Tensor:
        c = self.config
        out = drop_time_segments(mel, max_width=c.time_drop_width, n_stripes=c.time_stripes, fill=c.fill,
                                 generator=self.generator)
        return drop_freq_stripes(out, max_width=c.freq_drop_width, n_stripes=c.freq_stripes, fill=c.fill,
                                 generator=self.generator)

    def vector(self, x: torch.Tensor) -> torch.Tensor:
        return gaussian_noise(x, sigma=self.config.noise_sigma, generator=self.generator)
