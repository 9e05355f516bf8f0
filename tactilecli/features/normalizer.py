"""One ``Normalizer`` for both halves: training statistics applied to the model's inputs and outputs.

Two modes, chosen per array (as LeRobot's normalisation modes per feature):

- **mean/std** (``mean``, ``std``): ``(x - mean) / std``. The representation's ``mel`` (a
  scalar over bands, frames and microphones), ``wrench`` (6,) and ``velocity`` (3,) from the
  dataset's ``stats.json`` (:meth:`Normalizer.from_stats`); the policy's log-mel window.
- **min/max** (``low``, ``high``): to [-1, 1], ``(x - mid) / half`` with ``mid = (high + low) / 2``
  and ``half = max((high - low) / 2, 1e-3)`` (a constant dimension is centred, not divided by 0).
  The policy's ``qpos``, ``action``, ``object_xyz`` and ``tcp`` (:meth:`Normalizer.fit`).

Saved as :meth:`Normalizer.to_dict`: each mean/std array as ``{name: {"mean", "std"}}`` (the
layout of a dataset's ``stats.json``, and of a representation run's ``config.json``
``data.stats``), the min/max arrays under ``"low"`` and ``"high"`` (a policy run's
``config.json`` ``normalizer``). :meth:`Normalizer.from_dict` reads that and the policy runs
written before this class, whose log-mel statistics are ``mel_mean`` / ``mel_std``.

numpy only: ``features`` sits below ``dataset``, so the representation (``train``,
``evaluate``) and the policy import it from here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tactilecli.errors import DatasetError, ModelError

__all__ = ["Normalizer"]

#: A standard deviation at or below this in a dataset's ``stats.json`` is read as 1 (centred only).
STD_FLOOR = 1e-6
#: The smallest half-range of a min/max array (no division by 0 for a constant dimension).
HALF_RANGE_FLOOR = 1e-3
#: The dataset arrays a representation run standardises, with their channel counts (None: scalar).
REP_ARRAYS: dict[str, int | None] = {"mel": None, "wrench": 6, "velocity": 3}
_MINMAX = ("low", "high")


@dataclass
class Normalizer:
    """Per-array training statistics (module docstring).

    Args:
        mean: array name -> mean for ``(x - mean) / std``: a float for a scalar statistic, else a
            float32 array of the array's last dimension.
        std: array name -> standard deviation, as ``mean``.
        low: array name -> float32 minimum per last dimension, for the [-1, 1] scaling.
        high: array name -> float32 maximum per last dimension.
    """

    mean: dict[str, Any] = field(default_factory=dict)
    std: dict[str, Any] = field(default_factory=dict)
    low: dict[str, np.ndarray] = field(default_factory=dict)
    high: dict[str, np.ndarray] = field(default_factory=dict)

    # ---- construction ---------------------------------------------------------------------
    @classmethod
    def from_stats(cls, stats: Mapping[str, Any], where: str = "stats.json") -> Normalizer:
        """The representation's statistics from a dataset's ``stats.json`` (or a run's
        ``data.stats``): mel {mean, std} scalars, wrench {mean[6], std[6]}, velocity
        {mean[3], std[3]}. A std at or below 1e-6 becomes 1 (a constant channel is centred)."""
        mean: dict[str, Any] = {}
        std: dict[str, Any] = {}
        try:
            for name, channels in REP_ARRAYS.items():
                if channels is None:
                    m, s = float(stats[name]["mean"]), float(stats[name]["std"])
                    mean[name], std[name] = m, (s if s > STD_FLOOR else 1.0)
                else:
                    mean[name] = np.asarray(stats[name]["mean"], dtype=np.float32).reshape(channels)
                    sv = np.asarray(stats[name]["std"], dtype=np.float32).reshape(channels)
                    std[name] = np.where(sv > STD_FLOOR, sv, 1.0).astype(np.float32)
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(
                f"{where}: expected mel {{mean, std}}, wrench {{mean[6], std[6]}}, velocity {{mean[3], std[3]}} ({exc})"
            ) from exc
        return cls(mean=mean, std=std)

    @classmethod
    def fit(cls, arrays: Mapping[str, np.ndarray], mel_sample: np.ndarray) -> Normalizer:
        """The policy's statistics: min/max of each of ``arrays`` (rows are samples) and the
        mean/std of ``mel_sample`` (any shape; std floored at 1e-6)."""
        low = {k: np.asarray(v, dtype=np.float64).min(axis=0).astype(np.float32) for k, v in arrays.items()}
        high = {k: np.asarray(v, dtype=np.float64).max(axis=0).astype(np.float32) for k, v in arrays.items()}
        mel = np.asarray(mel_sample, dtype=np.float64)
        std = float(mel.std()) if mel.size else 1.0
        return cls(mean={"mel": float(mel.mean()) if mel.size else 0.0}, std={"mel": max(std, STD_FLOOR)},
                   low=low, high=high)

    # ---- mean/std -------------------------------------------------------------------------
    def standardize(self, key: str, x: Any) -> Any:
        """``(x - mean) / std`` of array ``key``, in ``x``'s own dtype (a float32 array stays float32)."""
        return (x - self.mean[key]) / self.std[key]

    def scale_mel(self, mel: np.ndarray) -> np.ndarray:
        """float32 [shape=(..., n_mics, bins, frames)]: the log-mel window standardised."""
        return np.asarray(self.standardize("mel", np.asarray(mel, dtype=np.float32)), dtype=np.float32)

    # ---- min/max --------------------------------------------------------------------------
    def _mid_half(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.low[key], self.high[key]
        return (hi + lo) / 2, np.maximum((hi - lo) / 2, HALF_RANGE_FLOOR).astype(np.float32)

    def half_range(self, key: str) -> np.ndarray:
        """float32 [shape=(dim,)]: physical units per scaled unit of ``key`` (an error of e scaled is e * this)."""
        return self._mid_half(key)[1]

    def scale(self, key: str, x: np.ndarray) -> np.ndarray:
        """float32: ``x`` scaled to [-1, 1] over the training range of ``key``."""
        mid, half = self._mid_half(key)
        return ((np.asarray(x, dtype=np.float32) - mid) / half).astype(np.float32)

    def unscale(self, key: str, x: np.ndarray) -> np.ndarray:
        """float32: the inverse of :meth:`scale`."""
        mid, half = self._mid_half(key)
        return (np.asarray(x, dtype=np.float32) * half + mid).astype(np.float32)

    # ---- files ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON: ``{name: {"mean", "std"}}`` per mean/std array, then ``"low"`` / ``"high"``
        when there are min/max arrays."""
        doc: dict[str, Any] = {}
        for name in self.mean:
            doc[name] = {"mean": _plain(self.mean[name]), "std": _plain(self.std[name])}
        if self.low:
            doc["low"] = {k: v.tolist() for k, v in self.low.items()}
            doc["high"] = {k: v.tolist() for k, v in self.high.items()}
        return doc

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], *, source: str) -> Normalizer:
        """The inverse of :meth:`to_dict` (also a policy run's older ``mel_mean`` / ``mel_std``);
        an incomplete block is one ModelError line naming ``source``."""
        try:
            if not isinstance(doc, Mapping):
                raise TypeError(f"a {type(doc).__name__}, not an object")
            has_minmax = [k for k in _MINMAX if k in doc]
            if len(has_minmax) == 1:
                raise KeyError(({"low", "high"} - set(has_minmax)).pop())
            low = {k: np.asarray(v, np.float32) for k, v in doc.get("low", {}).items()}
            high = {k: np.asarray(v, np.float32) for k, v in doc.get("high", {}).items()}
            if set(low) != set(high):
                raise KeyError(f"low and high name different arrays ({sorted(low)} / {sorted(high)})")
            mean: dict[str, Any] = {}
            std: dict[str, Any] = {}
            if "mel_mean" in doc or "mel_std" in doc:  # policy runs before the one Normalizer
                mean["mel"], std["mel"] = float(doc["mel_mean"]), float(doc["mel_std"])
            for name, block in doc.items():
                if name in _MINMAX or name in ("mel_mean", "mel_std"):
                    continue
                mean[name], std[name] = _read(block["mean"]), _read(block["std"])
            if not mean and not low:
                raise KeyError("no statistics")
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ModelError(f"{source}: normalisation block is incomplete ({exc!r}): expected low, high and "
                             "{name: {mean, std}} (or mel_mean, mel_std)") from exc
        return cls(mean=mean, std=std, low=low, high=high)


def _plain(v: Any) -> Any:
    return v.tolist() if isinstance(v, np.ndarray) else float(v)


def _read(v: Any) -> Any:
    """A JSON number as a float (a scalar statistic), a list as a float32 array."""
    if isinstance(v, (list, tuple)):
        return np.asarray(v, dtype=np.float32)
    return float(v)
