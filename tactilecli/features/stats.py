"""Normalisation statistics: streaming mean/std that merge across batches, trials and processes.

Moments are kept as (count, mean, M2) per channel and merged with Chan et al.'s parallel
update, so statistics over a large dataset are computed batch by batch (bounded memory) and are
exact up to float64 rounding whatever the order of batches.

The store's ``stats.json`` (docs/architecture.md)::

    {"mel": {"mean": float, "std": float},            # one scalar over all bands, frames, mics
     "wrench": {"mean": [6], "std": [6]},              # per channel fx fy fz tx ty tz
     "velocity": {"mean": [3], "std": [3]},            # per channel vx vy vz
     "count": {"mel": windows, "wrench": windows, ...}, "split": "train" | null}
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

__all__ = ["Moments", "normalise", "denormalise"]

#: A standard deviation below this is treated as this (a constant channel normalises to 0, not inf).
STD_FLOOR = 1e-6


@dataclass
class Moments:
    """Running per-channel moments over ``channels`` values.

    ``update(x, axis)``: x float [shape=(..., C, ...)] where ``axis`` is the channel axis, or
    ``axis=None`` for one scalar channel.
    """

    channels: int = 1
    count: float = 0.0
    mean: np.ndarray = field(default_factory=lambda: np.zeros(1))
    m2: np.ndarray = field(default_factory=lambda: np.zeros(1))

    def __post_init__(self) -> None:
        if self.mean.shape != (self.channels,):
            self.mean = np.zeros(self.channels)
            self.m2 = np.zeros(self.channels)

    def update(self, x: np.ndarray, axis: int | None = None) -> None:
        a = np.asarray(x, dtype=np.float64)
        if a.size == 0:
            return
        if axis is None:
            flat = a.reshape(1, -1)
        else:
            flat = np.moveaxis(a, axis, 0).reshape(a.shape[axis], -1)
        if flat.shape[0] != self.channels:
            raise ValueError(f"moments over {self.channels} channels got {flat.shape[0]}")
        n = float(flat.shape[1])
        mean = flat.mean(axis=1)
        m2 = ((flat - mean[:, None]) ** 2).sum(axis=1)
        self.merge(Moments(self.channels, n, mean, m2))

    def merge(self, other: Moments) -> None:
        if other.count == 0:
            return
        if self.count == 0:
            self.count, self.mean, self.m2 = other.count, other.mean.copy(), other.m2.copy()
            return
        n = self.count + other.count
        delta = other.mean - self.mean
        self.mean = self.mean + delta * (other.count / n)
        self.m2 = self.m2 + other.m2 + delta**2 * (self.count * other.count / n)
        self.count = n

    @property
    def std(self) -> np.ndarray:
        if self.count == 0:
            return np.ones(self.channels)
        return np.sqrt(self.m2 / self.count)

    def to_dict(self, *, scalar: bool = False) -> dict[str, Any]:
        if self.count == 0:
            mean, std = np.zeros(self.channels), np.ones(self.channels)
        else:
            mean, std = self.mean, np.maximum(self.std, STD_FLOOR)
        if scalar:
            return {"mean": float(mean[0]), "std": float(std[0])}
        return {"mean": [float(v) for v in mean], "std": [float(v) for v in std]}

    def state(self) -> dict[str, Any]:
        """Plain values (for passing between processes as JSON)."""
        return {"channels": self.channels, "count": self.count, "mean": self.mean.tolist(), "m2": self.m2.tolist()}

    @classmethod
    def from_state(cls, d: dict[str, Any]) -> Moments:
        return cls(int(d["channels"]), float(d["count"]), np.asarray(d["mean"], float), np.asarray(d["m2"], float))


def _stat_arrays(stats: dict[str, Any], like: torch.Tensor | np.ndarray, channel_axis: int | None):
    mean = np.asarray(stats["mean"], dtype=np.float64)
    std = np.maximum(np.asarray(stats["std"], dtype=np.float64), STD_FLOOR)
    if mean.ndim and channel_axis is not None:
        ndim = like.ndim
        ax = channel_axis % ndim
        shape = [1] * ndim
        shape[ax] = mean.shape[0]
        mean, std = mean.reshape(shape), std.reshape(shape)
    return mean, std


def normalise(x: torch.Tensor | np.ndarray, stats: dict[str, Any], *, channel_axis: int | None = -1):
    """(x - mean) / std with one entry of ``stats.json`` (``stats["wrench"]``, say).

    Per-channel statistics broadcast along ``channel_axis`` (-1 for wrench/velocity (…, 50, 6));
    scalar ones (mel) apply everywhere. Returns the same type as ``x`` (float32 for arrays).
    """
    mean, std = _stat_arrays(stats, x, channel_axis)
    if isinstance(x, torch.Tensor):
        m = torch.as_tensor(mean, dtype=x.dtype, device=x.device)
        s = torch.as_tensor(std, dtype=x.dtype, device=x.device)
        return (x - m) / s
    return ((np.asarray(x, dtype=np.float64) - mean) / std).astype(np.float32)


def denormalise(x: torch.Tensor | np.ndarray, stats: dict[str, Any], *, channel_axis: int | None = -1):
    """Inverse of :func:`normalise`."""
    mean, std = _stat_arrays(stats, x, channel_axis)
    if isinstance(x, torch.Tensor):
        m = torch.as_tensor(mean, dtype=x.dtype, device=x.device)
        s = torch.as_tensor(std, dtype=x.dtype, device=x.device)
        return x * s + m
    return (np.asarray(x, dtype=np.float64) * std + mean).astype(np.float32)
