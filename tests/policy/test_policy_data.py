from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tactilecli.errors import DatasetError
from tactilecli.policy.data import DemoSampler, open_demos, split_segments


def test_open_and_sample(demoset: Path) -> None:
    d = open_demos(demoset)
    assert d.image_size == (48, 48) and d.n_mics == 2
    s = DemoSampler(d, np.arange(len(d.segments)), 16)
    assert len(s) == int(d.segments["n_steps"].sum())
    last = int(d.segments["n_steps"].iloc[0]) - 1  # final step of segment 0
    raw = s.gather(np.array([last, 0]))
    assert raw["action"].shape == (2, 16, 8) and raw["ext"].shape == (2, 48, 48, 3)
    assert raw["action_is_pad"][0, 0] == False and raw["action_is_pad"][0, 1:].all()  # noqa: E712
    np.testing.assert_array_equal(raw["action"][0, 1:], np.repeat(raw["action"][0, :1], 15, 0))  # padded with the last action
    assert not raw["action_is_pad"][1].any()
    np.testing.assert_array_equal(raw["ext"][1], d.ext[0])


def test_mel_lag_takes_an_earlier_window_of_the_same_segment(demoset: Path) -> None:
    d = open_demos(demoset)
    s = DemoSampler(d, np.array([1]), 16)  # segment 1 only: it does not start at step 0
    first = int(d.segments["first_step"].iloc[1])
    rows = np.array([5, 0, 2, 9])
    raw = s.gather(rows, mel_lag=np.array([3, 4, 0, 100]))
    assert not np.array_equal(d.mel[first + 2], d.mel[first + 5])  # neighbouring windows differ
    heard = [first + 2, first, first + 2, first]  # 5-3; 0-4 and 9-100 stop at the segment's first step
    np.testing.assert_array_equal(raw["mel"], np.asarray(d.mel[heard]))
    plain = s.gather(rows)
    np.testing.assert_array_equal(plain["mel"], np.asarray(d.mel[first + rows]))
    np.testing.assert_array_equal(raw["action"], plain["action"])  # only the window moves
    np.testing.assert_array_equal(raw["qpos"], plain["qpos"])


def test_split_is_by_episode(demoset: Path) -> None:
    d = open_demos(demoset)
    train, val = split_segments(d, 0.2, seed=0)
    eps_t = set(d.segments.loc[train, "episode_id"])
    eps_v = set(d.segments.loc[val, "episode_id"])
    assert eps_t and eps_v and not eps_t & eps_v
    assert len(train) + len(val) == len(d.segments)
    assert np.array_equal(split_segments(d, 0.2, seed=0)[1], val)


def test_failed_expert_segments_are_left_out(demoset: Path, tmp_path: Path) -> None:
    d = _copy(demoset, tmp_path)
    seg = pd.read_parquet(d / "segments.parquet")
    seg.loc[0, "expert_success"] = False
    seg.to_parquet(d / "segments.parquet")
    demos = open_demos(d)
    train, val = split_segments(demos, 0.2, seed=0)
    assert 0 not in set(train.tolist()) | set(val.tolist())
    assert len(train) + len(val) == len(seg) - 1
    train_all, val_all = split_segments(demos, 0.2, seed=0, include_failed=True)
    assert len(train_all) + len(val_all) == len(seg)
    # dropping a failure never moves a good segment across the split
    assert set(train.tolist()) <= set(train_all.tolist()) and set(val.tolist()) <= set(val_all.tolist())


def _copy(demoset: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "d"
    shutil.copytree(demoset, dst)
    return dst


def test_missing_folder_and_manifest(tmp_path: Path, demoset: Path) -> None:
    with pytest.raises(DatasetError, match="not a folder"):
        open_demos(tmp_path / "nope")
    d = _copy(demoset, tmp_path)
    (d / "manifest.json").unlink()
    with pytest.raises(DatasetError, match="manifest.json: missing"):
        open_demos(d)


def test_wrong_format(tmp_path: Path, demoset: Path) -> None:
    d = _copy(demoset, tmp_path)
    (d / "manifest.json").write_text(json.dumps({"format": "tactilecli-dataset"}))
    with pytest.raises(DatasetError, match="format 'tactilecli-dataset': expected 'tactilecli-demos'"):
        open_demos(d)
    (d / "manifest.json").write_text("{not json")
    with pytest.raises(DatasetError, match="invalid JSON"):
        open_demos(d)


def test_missing_column_and_bad_ranges(tmp_path: Path, demoset: Path) -> None:
    d = _copy(demoset, tmp_path)
    seg = pd.read_parquet(d / "segments.parquet")
    seg.drop(columns=["object_x"]).to_parquet(d / "segments.parquet")
    with pytest.raises(DatasetError, match=r"missing columns \['object_x'\]"):
        open_demos(d)
    seg.loc[0, "n_steps"] = 10_000
    seg.to_parquet(d / "segments.parquet")
    with pytest.raises(DatasetError, match="point outside"):
        open_demos(d)


def test_bad_array_shapes(tmp_path: Path, demoset: Path) -> None:
    d = _copy(demoset, tmp_path)
    np.save(d / "qpos.npy", np.zeros((3, 7), np.float32))
    with pytest.raises(DatasetError, match=r"qpos.npy: shape \(3, 7\)"):
        open_demos(d)
    d2 = tmp_path / "d2"
    shutil.copytree(demoset, d2)
    n = np.load(d2 / "ext.npy", mmap_mode="r").shape[0]
    np.save(d2 / "wrist.npy", np.zeros((n, 48, 48, 3), np.float32))
    with pytest.raises(DatasetError, match="wrist.npy: shape .* float32: expected"):
        open_demos(d2)
    (d2 / "mel.npy").unlink()
    np.save(d2 / "wrist.npy", np.zeros((n, 48, 48, 3), np.uint8))
    with pytest.raises(DatasetError, match="mel.npy: missing"):
        open_demos(d2)


def test_arrays_come_from_the_one_loader(tmp_path: Path, demoset: Path) -> None:
    """open_demos maps its arrays through dataset.demos.load_demo_arrays: the same bytes as the
    .npy files (as the ingest-demos reader and the LeRobot export see them), target included."""
    from tactilecli.dataset.demos import load_demo_arrays

    d = _copy(demoset, tmp_path)
    n = np.load(d / "qpos.npy", mmap_mode="r").shape[0]
    np.save(d / "target.npy", np.random.default_rng(0).uniform(0, 1, (n, 3)).astype(np.float32))
    demos, loaded = open_demos(d), load_demo_arrays(d)
    for name in ("qpos", "action", "ext", "wrist", "mel", "target"):
        ours, theirs = getattr(demos, name), loaded[name]
        assert isinstance(ours, np.memmap) and not ours.flags.writeable
        assert ours.dtype == theirs.dtype and ours.shape == theirs.shape
        assert ours.tobytes() == theirs.tobytes() == np.load(d / f"{name}.npy").tobytes()
    np.save(d / "target.npy", np.zeros((n, 2), np.float32))
    with pytest.raises(DatasetError, match=r"target.npy: shape \(\d+, 2\): expected"):
        open_demos(d)
    (d / "ext.npy").write_bytes(b"not an array")
    with pytest.raises(DatasetError, match="ext.npy: not a readable .npy array"):
        open_demos(d)
