"""Augmentations: what they drop, reproducibility, no mutation, batch independence."""

from __future__ import annotations

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from tactilecli.errors import ConfigError
from tactilecli.features.augment import (
    Augment,
    AugmentConfig,
    drop_freq_stripes,
    drop_time_segments,
    gaussian_noise,
)


def gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


@settings(max_examples=30)
@given(b=st.integers(1, 4), mics=st.integers(1, 2), width=st.integers(0, 20), stripes=st.integers(0, 4),
       seed=st.integers(0, 1000))
def test_time_drop_drops_whole_frames_within_bounds(b: int, mics: int, width: int, stripes: int, seed: int) -> None:
    mel = torch.randn(b, mics, 64, 69) + 5.0  # never 0 before dropping
    out = drop_time_segments(mel, max_width=width, n_stripes=stripes, fill=0.0, generator=gen(seed))
    assert out.shape == mel.shape and out.dtype == mel.dtype
    dropped = out == 0
    # A frame is dropped for every band and mic of an example, or not at all.
    per_frame = dropped.all(dim=(1, 2))
    assert (dropped.any(dim=(1, 2)) == per_frame).all()
    assert (per_frame.sum(dim=1) <= max(0, width - 1) * stripes).all()
    kept = ~dropped
    assert torch.equal(out[kept], mel[kept])


def test_freq_drop_drops_whole_bands() -> None:
    mel = torch.randn(4, 2, 64, 69) + 5.0
    out = drop_freq_stripes(mel, max_width=10, n_stripes=2, generator=gen(1))
    dropped = out == 0
    per_band = dropped.all(dim=(1, 3))
    assert (dropped.any(dim=(1, 3)) == per_band).all() and per_band.any()


def test_reproducible_and_no_mutation() -> None:
    mel = torch.randn(8, 2, 64, 69)
    before = mel.clone()
    a = Augment(generator=gen(3)).mel(mel)
    b = Augment(generator=gen(3)).mel(mel)
    assert torch.equal(a, b) and torch.equal(mel, before)
    c = Augment(generator=gen(4)).mel(mel)
    assert not torch.equal(a, c)
    # Examples are masked independently.
    masks = (a == 0).flatten(1)
    assert len({tuple(m.tolist()) for m in masks}) > 1


def test_gaussian_noise_statistics() -> None:
    x = torch.zeros(2000, 50, 6)
    y = gaussian_noise(x, sigma=0.02, generator=gen(0))
    assert y.std().item() == pytest.approx(0.02, rel=0.02) and abs(y.mean().item()) < 1e-3
    assert torch.equal(x, torch.zeros_like(x))
    assert torch.equal(gaussian_noise(x, sigma=0.0), x)
    assert torch.equal(Augment(generator=gen(5)).vector(x), gaussian_noise(x, sigma=0.02, generator=gen(5)))


def test_errors() -> None:
    with pytest.raises(ConfigError, match="expected a tensor"):
        drop_time_segments(torch.zeros(69))
    with pytest.raises(ConfigError, match="sigma -1"):
        gaussian_noise(torch.zeros(3), sigma=-1)
    with pytest.raises(ConfigError, match="time_stripes -1"):
        AugmentConfig(time_stripes=-1)
