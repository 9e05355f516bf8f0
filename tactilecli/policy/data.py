"""Reading a demonstration dataset (layout "Demonstration dataset" in docs/architecture.md).

``open_demos(path)`` checks the manifest, the segment table and the arrays' shapes, and maps the
arrays read-only. ``DemoSampler`` turns step indices into training batches: the observation at
step t and the chunk of ``chunk_size`` actions from t, padded with the segment's last action
past its end (``action_is_pad`` marks the padding, which the loss ignores).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tactilecli.dataset.demos import load_demo_arrays
from tactilecli.errors import DatasetError
from tactilecli.labels import AXES
from tactilecli.policy.act.keys import ACTION, ACTION_IS_PAD, EXT, MEL, QPOS, SEGMENT, TCP, WRIST

__all__ = ["DemoSet", "DemoSampler", "action_layout", "open_demos", "split_segments"]

SEGMENT_COLUMNS: tuple[str, ...] = (
    "segment_id", "episode_id", "task", "strategy", "object_id", *AXES,
    "object_x", "object_y", "object_z", "n_steps", "first_step",
)


@dataclass
class DemoSet:
    """A demonstration dataset opened read-only.

    qpos/action: float32 (S, 8); ext/wrist: uint8 (S, H, W, 3); mel: float32 (S, n_mics, 64, 139).
    """

    path: Path
    manifest: dict[str, Any]
    segments: pd.DataFrame
    qpos: np.ndarray
    action: np.ndarray
    ext: np.ndarray
    wrist: np.ndarray
    mel: np.ndarray
    target: np.ndarray | None = None  # float32 (S, 3) per-step target object centre (m), when ingested
    tcp: np.ndarray | None = None  # float32 (S, 9) TCP pose from forward kinematics, see with_tcp()
    action_tcp: np.ndarray | None = None  # float32 (S, 9) TCP pose of each action's joint targets

    def with_tcp(self, *, actions: bool = False) -> DemoSet:
        """Compute the TCP pose of every step from the joints (``tcp``: float32 (S, 9)), and with
        ``actions`` that of every action's joint targets (``action_tcp``), once."""
        from tactilecli.scenes.kinematics import tcp_features

        if self.tcp is None:
            self.tcp = tcp_features(np.asarray(self.qpos))
        if actions and self.action_tcp is None:
            self.action_tcp = tcp_features(np.asarray(self.action))
        return self

    @property
    def image_size(self) -> tuple[int, int]:
        return int(self.ext.shape[1]), int(self.ext.shape[2])

    @property
    def n_mics(self) -> int:
        return int(self.mel.shape[1])

    def object_xyz(self) -> np.ndarray:
        """float32 (n_segments, 3) object positions in metres."""
        return self.segments[["object_x", "object_y", "object_z"]].to_numpy(np.float32)

    def labels(self, i: int) -> dict[str, str]:
        row = self.segments.iloc[i]
        return {axis: str(row[axis]) for axis in AXES}


def open_demos(path: str | Path) -> DemoSet:
    """Open ``DEMOSET/``; a missing file, a wrong format or inconsistent shapes is a DatasetError."""
    root = Path(path)
    if not root.is_dir():
        raise DatasetError(f"{root}: not a folder: expected a demonstration dataset (tactilecli ingest-demos)")
    manifest_path = root / "manifest.json"
    try:
        manifest = json.loads(manifest_path.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{manifest_path}: missing: expected a demonstration dataset made by ingest-demos") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{manifest_path}: invalid JSON ({exc.msg} at line {exc.lineno})") from exc
    if manifest.get("format") != "tactilecli-demos":
        raise DatasetError(f"{manifest_path}: format {manifest.get('format')!r}: expected 'tactilecli-demos'")
    seg_path = root / "segments.parquet"
    try:
        segments = pd.read_parquet(seg_path)
    except FileNotFoundError:
        raise DatasetError(f"{seg_path}: missing: expected the segment table") from None
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise DatasetError(f"{seg_path}: unreadable parquet ({exc})") from exc
    missing = [c for c in SEGMENT_COLUMNS if c not in segments.columns]
    if missing:
        raise DatasetError(f"{seg_path}: missing columns {missing}: expected {list(SEGMENT_COLUMNS)}")
    if segments.empty:
        raise DatasetError(f"{seg_path}: no segments: expected at least one demonstration")
    arrays = load_demo_arrays(root)  # the one reader of the arrays (ingest-demos' layout, memory-mapped)
    target = arrays.pop("target", None)
    n = arrays["qpos"].shape[0]
    expect = {"qpos": (n, 8), "action": (n, 8)}
    for name, shape in expect.items():
        if arrays[name].shape != shape:
            raise DatasetError(f"{root / (name + '.npy')}: shape {arrays[name].shape}: expected {shape}")
    for name in ("ext", "wrist"):
        a = arrays[name]
        if a.ndim != 4 or a.shape[0] != n or a.shape[3] != 3 or a.dtype != np.uint8:
            raise DatasetError(f"{root / (name + '.npy')}: shape {a.shape} {a.dtype}: expected ({n}, H, W, 3) uint8")
    if arrays["ext"].shape != arrays["wrist"].shape:
        raise DatasetError(f"{root}: ext {arrays['ext'].shape} and wrist {arrays['wrist'].shape}: expected the same image size")
    mel = arrays["mel"]
    if mel.ndim != 4 or mel.shape[0] != n:
        raise DatasetError(f"{root / 'mel.npy'}: shape {mel.shape}: expected ({n}, n_mics, 64, 139)")
    ends = segments["first_step"].to_numpy() + segments["n_steps"].to_numpy()
    if (segments["n_steps"] <= 0).any() or (segments["first_step"] < 0).any() or (ends > n).any():
        bad = segments.loc[(ends > n) | (segments["n_steps"] <= 0), "segment_id"].tolist()[:3]
        raise DatasetError(f"{seg_path}: segments {bad} point outside the {n} steps of the arrays")
    segments = segments.reset_index(drop=True)
    if target is not None:
        if target.shape != (n, 3):
            raise DatasetError(f"{root / 'target.npy'}: shape {target.shape}: expected ({n}, 3)")
    return DemoSet(path=root, manifest=manifest, segments=segments, target=target, **arrays)


def split_segments(demos: DemoSet, val_fraction: float, seed: int, *,
                   include_failed: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """80/20 split by episode (seeded): (train segment indices, validation segment indices).

    Segments the expert failed (``expert_success`` false: a slip, a short pour) are left out of
    both unless ``include_failed``: a policy should not imitate them. The split is drawn over
    all episodes, so dropping failures does not move a good episode between train and val.
    """
    episodes = np.array(sorted(demos.segments["episode_id"].astype(str).unique()))
    rng = np.random.default_rng(seed)
    rng.shuffle(episodes)
    n_val = int(round(len(episodes) * val_fraction))
    if len(episodes) >= 2:
        n_val = min(max(n_val, 1), len(episodes) - 1)
    else:
        n_val = 0
    val_eps = set(episodes[:n_val].tolist())
    is_val = demos.segments["episode_id"].astype(str).isin(val_eps).to_numpy()
    keep = np.ones(len(demos.segments), dtype=bool)
    if not include_failed and "expert_success" in demos.segments.columns:
        keep = demos.segments["expert_success"].fillna(True).astype(bool).to_numpy()
    return np.flatnonzero(~is_val & keep), np.flatnonzero(is_val & keep)


def action_layout(model: Any) -> dict[str, bool]:
    """The :class:`DemoSampler` keywords that give a model config's action rows (``tcp_action``,
    ``object_frame``, ``tcp_blend``): what training and the diagnostics read, one way."""
    return {"tcp_action": bool(model.tcp_action), "object_frame": bool(model.use_position),
            "tcp_blend": bool(model.tcp_blend)}


class DemoSampler:
    """Step indices of some segments, and batch assembly for a chunk size.

    ``tcp_action`` (``model.tcp_action``): each action row is the 8 joint/gripper targets followed
    by the TCP pose of the joint targets (9), its position relative to the segment's object
    (``object_frame``, the position the context gives the policy) or in the base frame; with
    ``tcp_blend`` also the base-frame TCP position (3) after it (``model.tcp_blend``)."""

    def __init__(self, demos: DemoSet, segment_ids: np.ndarray, chunk_size: int, *, images: bool = True,
                 mel: bool = True, tcp_action: bool = False, object_frame: bool = True,
                 tcp_blend: bool = False) -> None:
        self.demos = demos
        self.chunk_size = chunk_size
        self.images = images
        self.mel = mel
        self.tcp_action = tcp_action
        self.tcp_blend = tcp_action and tcp_blend
        if tcp_action:
            demos.with_tcp(actions=True)
            self._origin = demos.object_xyz() if object_frame else np.zeros((len(demos.segments), 3), np.float32)
        seg = demos.segments
        firsts = seg["first_step"].to_numpy(np.int64)
        lens = seg["n_steps"].to_numpy(np.int64)
        steps, owners = [], []
        for i in segment_ids:
            steps.append(np.arange(firsts[i], firsts[i] + lens[i]))
            owners.append(np.full(lens[i], i))
        self.steps = np.concatenate(steps) if steps else np.zeros(0, np.int64)
        self.owner = np.concatenate(owners) if owners else np.zeros(0, np.int64)
        self._first = firsts
        self._end = firsts + lens  # exclusive end step per segment

    def __len__(self) -> int:
        return int(self.steps.shape[0])

    def actions(self, steps: np.ndarray, owners: np.ndarray) -> np.ndarray:
        """float32 (N, action_dim): the action rows of demo ``steps`` of segments ``owners``."""
        a = np.asarray(self.demos.action[steps], np.float32)
        if not self.tcp_action:
            return a
        assert self.demos.action_tcp is not None  # with_tcp(actions=True) in __init__
        pose = np.array(self.demos.action_tcp[steps], np.float32)
        base = pose[:, :3].copy()
        pose[:, :3] -= self._origin[owners]
        return np.concatenate([a, pose, base] if self.tcp_blend else [a, pose], axis=1)

    def gather(self, rows: np.ndarray, mel_lag: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Raw arrays for sample rows (indices into ``self.steps``); sorted reads from the memmaps.
        ``mel_lag`` (per row, steps >= 0): take the log-mel window of that many steps earlier in
        the row's segment (at most back to its first step)."""
        d = self.demos
        step = self.steps[rows]
        owner = self.owner[rows]
        end = self._end[owner]
        idx = step[:, None] + np.arange(self.chunk_size)[None]  # (B, C)
        pad = idx >= end[:, None]
        idx = np.minimum(idx, (end - 1)[:, None])
        order = np.argsort(step)
        inv = np.argsort(order)
        s_sorted = step[order]
        out = {
            QPOS: np.asarray(d.qpos[step], np.float32),
            ACTION: self.actions(idx.ravel(), np.repeat(owner, self.chunk_size)).reshape(len(rows), self.chunk_size, -1),
            ACTION_IS_PAD: pad,
            SEGMENT: owner,
        }
        if self.images:
            out[EXT] = np.asarray(d.ext[s_sorted])[inv]
            out[WRIST] = np.asarray(d.wrist[s_sorted])[inv]
        if self.mel and mel_lag is not None:
            heard = np.maximum(step - np.asarray(mel_lag, np.int64), self._first[owner])
            o = np.argsort(heard)
            out[MEL] = np.asarray(d.mel[heard[o]], np.float32)[np.argsort(o)]
        elif self.mel:
            out[MEL] = np.asarray(d.mel[s_sorted], np.float32)[inv]
        if d.tcp is not None:
            out[TCP] = np.asarray(d.tcp[step], np.float32)
        return out
