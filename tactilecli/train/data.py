"""From a dataset store to model batches: trial selection, the stratified split, normalisation,
padding, and the training augmentations.

A batch of B trials is a dict of tensors (see :mod:`tactilecli.models.model`):
``mel`` (N, n_mics, 64, 69), ``wrench`` (N, 50, 6), ``velocity`` (N, 50, 3) normalised with the
training statistics; ``win_trial``/``win_pos`` (N,) long; ``window_valid`` (B, T) bool; ``ep``
(B, T) long (EP index 0..5, -1 for transit and padding); ``end_s`` (B, T) float window end time in
seconds from the trial's start; ``labels`` (B, 4) long class indices in ``AXES`` order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from tactilecli.dataset import Dataset
from tactilecli.errors import DatasetError
from tactilecli.features.normalizer import Normalizer
from tactilecli.labels import AXES, AXIS_CLASSES, EP_ORDER

__all__ = ["TrialIndex", "build_index", "collate", "stratified_split"]

_EP_INDEX = {ep.value: i for i, ep in enumerate(EP_ORDER)}


@dataclass
class TrialIndex:
    """Rows and labels of the trials a stage uses. ``rows[i]`` are dataset rows (time order) of the
    windows trial i contributes; ``ep[i]``/``end_s[i]`` the matching EP index and end time."""

    dataset: Dataset
    trial_ids: list[str]
    labels: np.ndarray  # (n, 4) int64
    rows: list[np.ndarray]
    ep: list[np.ndarray]
    end_s: list[np.ndarray]
    duration_s: np.ndarray  # (n,)

    def __len__(self) -> int:
        return len(self.trial_ids)

    def config_keys(self) -> list[tuple[int, ...]]:
        return [tuple(int(v) for v in row) for row in self.labels]


def build_index(ds: Dataset, trial_ids: Sequence[str], *, include_transit: bool = False) -> TrialIndex:
    """Collect each trial's usable windows (``valid``; EP windows only unless ``include_transit``)."""
    trials = ds.trials.set_index("trial_id", drop=False)
    win = ds.windows
    valid_col = win["valid"].to_numpy().astype(bool)
    ep_names = win["ep"].astype(str).to_numpy()
    ep_idx = np.array([_EP_INDEX.get(e, -1) for e in ep_names], dtype=np.int64)
    start_col = win["start_s"].to_numpy(dtype=np.float64)
    end_col = win["end_s"].to_numpy(dtype=np.float64)
    labels, rows, eps, ends, durations = [], [], [], [], []
    for tid in trial_ids:
        if tid not in trials.index:
            raise DatasetError(f"{ds.path}: no trial {tid!r}")
        t = trials.loc[tid]
        lab = []
        for axis in AXES:
            value = str(t[axis])
            if value not in AXIS_CLASSES[axis]:
                raise DatasetError(
                    f"{ds.path}: trial {tid!r}: {axis} {value!r} (expected one of {', '.join(AXIS_CLASSES[axis])})"
                )
            lab.append(AXIS_CLASSES[axis].index(value))
        first, n = int(t["first_window"]), int(t["n_windows"])
        r = np.arange(first, first + n)
        keep = valid_col[r] & ((ep_idx[r] >= 0) | include_transit)
        r = r[keep]
        if len(r) == 0:
            raise DatasetError(f"{ds.path}: trial {tid!r} has no valid EP window (expected at least one)")
        t0 = float(start_col[first]) if n else 0.0
        labels.append(lab)
        rows.append(r)
        eps.append(ep_idx[r])
        ends.append(end_col[r] - t0)
        durations.append(float(t["duration_s"]))
    return TrialIndex(
        ds, [str(t) for t in trial_ids], np.asarray(labels, dtype=np.int64).reshape(-1, 4), rows, eps, ends,
        np.asarray(durations, dtype=np.float64),
    )


def stratified_split(keys: Sequence[tuple[int, ...]], fraction: float, seed: int) -> tuple[list[int], list[int]]:
    """Split positions into (train, val) stratified by configuration ``keys``.

    The validation size is ``round(fraction * n)``; each configuration gives ``floor(fraction *
    n_c)`` trials and the remainder goes to the configurations with the largest fractional parts
    (ties broken by the seeded shuffle). A configuration never gives its last trial.
    """
    rng = np.random.default_rng([seed, 7919])
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    order = sorted(groups)
    for k in order:
        rng.shuffle(groups[k])
    want = int(round(fraction * len(keys)))
    quota = {k: int(np.floor(fraction * len(groups[k]))) for k in order}
    quota = {k: min(q, len(groups[k]) - 1) for k, q in quota.items()}
    rest = want - sum(quota.values())
    tiebreak = rng.permutation(len(order))
    ranked = sorted(
        range(len(order)), key=lambda j: (-(fraction * len(groups[order[j]]) - quota[order[j]]), tiebreak[j])
    )
    for j in ranked:
        if rest <= 0:
            break
        k = order[j]
        if quota[k] < len(groups[k]) - 1:
            quota[k] += 1
            rest -= 1
    val = sorted(i for k in order for i in groups[k][: quota[k]])
    train = sorted(set(range(len(keys))) - set(val))
    return train, val


def _spec_augment(mel: torch.Tensor, g: torch.Generator, *, stripes: int = 2, time_w: int = 8, freq_w: int = 8) -> torch.Tensor:
    """Drop ``stripes`` random time segments (< time_w frames) and mel stripes (< freq_w bins) per
    window, setting them to 0 (the normalised mean), as PANN's SpecAugmentation does."""
    n, _, n_mels, n_frames = mel.shape
    keep = torch.ones(n, 1, n_mels, n_frames, dtype=torch.bool)
    frames = torch.arange(n_frames).view(1, 1, 1, -1)
    bins = torch.arange(n_mels).view(1, 1, -1, 1)
    for _ in range(stripes):
        w = torch.randint(0, time_w, (n, 1, 1, 1), generator=g)
        s = (torch.rand(n, 1, 1, 1, generator=g) * (n_frames - w + 1)).long()
        keep &= ~((frames >= s) & (frames < s + w))
        w = torch.randint(0, freq_w, (n, 1, 1, 1), generator=g)
        s = (torch.rand(n, 1, 1, 1, generator=g) * (n_mels - w + 1)).long()
        keep &= ~((bins >= s) & (bins < s + w))
    return mel * keep


def _sample_windows(ep: np.ndarray, per_ep: int, generator: torch.Generator | None) -> np.ndarray:
    """Sorted positions: up to ``per_ep`` random windows of each EP value in ``ep``."""
    g = generator if generator is not None else torch.Generator().manual_seed(0)
    keep = []
    for e in np.unique(ep):
        members = np.flatnonzero(ep == e)
        if len(members) > per_ep:
            members = members[torch.randperm(len(members), generator=g)[:per_ep].numpy()]
        keep.append(members)
    return np.sort(np.concatenate(keep))


def collate(
    index: TrialIndex,
    positions: Sequence[int],
    norm: Normalizer,
    *,
    augment: bool = False,
    noise_sigma: float = 0.02,
    generator: torch.Generator | None = None,
    windows_per_ep: int = 0,
) -> dict[str, torch.Tensor]:
    """Build the batch of the trials at ``positions`` of ``index`` (augmented when ``augment``).

    ``windows_per_ep`` > 0 keeps, per trial, that many windows drawn without replacement from
    each EP (all of an EP that has fewer; transit windows count as one more group), in time
    order, drawn with ``generator``: cheaper steps, and a different view of each trial per step.
    """
    ds = index.dataset
    picks: list[np.ndarray | slice] = [_sample_windows(index.ep[p], windows_per_ep, generator) for p in positions] if windows_per_ep > 0 \
        else [slice(None)] * len(positions)
    rows = [index.rows[p][k] for p, k in zip(positions, picks)]
    lengths = [len(r) for r in rows]
    b, t = len(rows), max(lengths)
    flat = np.concatenate(rows)
    # contiguous runs read fastest from the memmaps; a trial's rows are increasing
    mel = norm.standardize("mel", np.asarray(ds.mel[flat], dtype=np.float32))
    wrench = norm.standardize("wrench", np.asarray(ds.wrench[flat], dtype=np.float32))
    vel = norm.standardize("velocity", np.asarray(ds.velocity[flat], dtype=np.float32))
    win_trial = np.repeat(np.arange(b), lengths)
    win_pos = np.concatenate([np.arange(n) for n in lengths])
    valid = np.zeros((b, t), dtype=bool)
    ep = np.full((b, t), -1, dtype=np.int64)
    end_s = np.zeros((b, t), dtype=np.float32)
    for i, (p, k) in enumerate(zip(positions, picks)):
        valid[i, : lengths[i]] = True
        ep[i, : lengths[i]] = index.ep[p][k]
        end_s[i, : lengths[i]] = index.end_s[p][k]
    batch = {
        "mel": torch.from_numpy(np.ascontiguousarray(mel)),
        "wrench": torch.from_numpy(np.ascontiguousarray(wrench)),
        "velocity": torch.from_numpy(np.ascontiguousarray(vel)),
        "win_trial": torch.from_numpy(win_trial),
        "win_pos": torch.from_numpy(win_pos),
        "window_valid": torch.from_numpy(valid),
        "ep": torch.from_numpy(ep),
        "end_s": torch.from_numpy(end_s),
        "labels": torch.from_numpy(index.labels[list(positions)]),
    }
    if augment:
        g = generator if generator is not None else torch.Generator().manual_seed(0)
        batch["mel"] = _spec_augment(batch["mel"], g)
        batch["wrench"] = batch["wrench"] + noise_sigma * torch.randn(batch["wrench"].shape, generator=g)
        batch["velocity"] = batch["velocity"] + noise_sigma * torch.randn(batch["velocity"].shape, generator=g)
    return batch
