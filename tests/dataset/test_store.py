"""The store round-trips, is written atomically, and refuses damaged or foreign folders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tactilecli.dataset import open_dataset, write_store
from tactilecli.dataset.store import TRIAL_COLUMNS
from tactilecli.errors import DatasetError


def tiny_tables(counts: dict[str, int], splits: dict[str, str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    trials, windows, first = [], [], 0
    for tid, n in counts.items():
        trials.append({
            "trial_id": tid, "split": splits[tid], "source": f"{tid}.mcap", "sha256": "0" * 64,
            "object_id": f"obj-{tid}", "content": "liquid", "fill": "half", "material": "glass",
            "rigidity": None, "duration_s": 0.25 * n + 0.25, "n_windows": n, "first_window": first,
        })
        for k in range(n):
            windows.append({"trial_id": tid, "window_index": k, "start_s": 0.25 * k, "end_s": 0.25 * k + 0.5,
                            "ep": "swing" if k else "transit", "ep_index": 0 if k else -1, "valid": True})
        first += n
    return pd.DataFrame(trials), pd.DataFrame(windows)


def tiny_arrays(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {
        "mel": rng.normal(-40, 10, (n, 2, 64, 69)).astype(np.float32),
        "wrench": rng.normal(0, 1, (n, 50, 6)).astype(np.float32),
        "velocity": rng.normal(0, 0.1, (n, 50, 3)).astype(np.float32),
    }


STATS = {"mel": {"mean": -40.0, "std": 10.0}, "wrench": {"mean": [0.0] * 6, "std": [1.0] * 6},
         "velocity": {"mean": [0.0] * 3, "std": [0.1] * 3}}


def test_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    trials, windows = tiny_tables({"a": 3, "b": 2}, {"a": "train", "b": "seen"})
    arrays = tiny_arrays(5, rng)
    # One array handed over as an already-written file (the streaming path).
    wpath = tmp_path / "w.npy"
    np.save(wpath, arrays["wrench"])
    out = write_store(tmp_path / "ds", trials=trials, windows=windows,
                      arrays={"mel": arrays["mel"], "wrench": wpath, "velocity": arrays["velocity"]},
                      stats=STATS, extra_manifest={"window_s": 0.5, "hop_s": 0.25})
    assert not wpath.exists()
    ds = open_dataset(out)
    assert len(ds) == 5 and ds.n_mics == 2
    assert ds.manifest["arrays"]["mel"] == {"shape": [5, 2, 64, 69], "dtype": "float32", "file": "mel.npy"}
    assert isinstance(ds.mel, np.memmap)
    np.testing.assert_array_equal(ds.mel, arrays["mel"])
    np.testing.assert_array_equal(ds.wrench, arrays["wrench"])
    assert ds.trial_slice("b") == slice(3, 5)
    assert ds.split("train") == ["a"] and ds.splits == ["seen", "train"]
    assert ds.stats == STATS
    assert list(ds.trials.columns) == list(TRIAL_COLUMNS)
    assert ds.trials.loc[0, "rigidity"] is None
    assert not list(tmp_path.glob("ds.partial-*"))
    with pytest.raises(DatasetError, match="no split 'unseen'"):
        ds.split("unseen")
    with pytest.raises(DatasetError, match="no trial 'zz'"):
        ds.trial_slice("zz")


def test_rewrite_replaces_and_failed_write_leaves_old_store(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    trials, windows = tiny_tables({"a": 2}, {"a": "train"})
    out = tmp_path / "ds"
    write_store(out, trials=trials, windows=windows, arrays=tiny_arrays(2, rng), stats=STATS)
    first_mel = np.array(open_dataset(out).mel)
    bad = tiny_arrays(2, rng)
    bad["wrench"] = bad["wrench"][:1]
    with pytest.raises(DatasetError, match="'wrench' has 1 rows but mel has 2"):
        write_store(out, trials=trials, windows=windows, arrays=bad, stats=STATS)
    np.testing.assert_array_equal(open_dataset(out).mel, first_mel)
    assert not list(tmp_path.glob("ds.partial-*"))
    write_store(out, trials=trials, windows=windows, arrays=tiny_arrays(2, rng), stats=STATS)
    assert not np.array_equal(open_dataset(out).mel, first_mel)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]


def test_refuses_inconsistent_tables(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    trials, windows = tiny_tables({"a": 2, "b": 2}, {"a": "train", "b": "train"})
    windows.loc[1, "trial_id"] = "b"
    with pytest.raises(DatasetError, match="not all trial 'a'"):
        write_store(tmp_path / "ds", trials=trials, windows=windows, arrays=tiny_arrays(4, rng), stats=STATS)
    trials, windows = tiny_tables({"a": 2}, {"a": "train"})
    with pytest.raises(DatasetError, match="missing columns"):
        write_store(tmp_path / "ds", trials=trials.drop(columns=["split"]), windows=windows,
                    arrays=tiny_arrays(2, rng), stats=STATS)


def test_refuses_to_overwrite_foreign_folder(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    out = tmp_path / "notes"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    trials, windows = tiny_tables({"a": 1}, {"a": "train"})
    with pytest.raises(DatasetError, match="refusing to overwrite"):
        write_store(out, trials=trials, windows=windows, arrays=tiny_arrays(1, rng), stats=STATS)
    assert (out / "thesis.tex").read_text() == "precious"


def test_open_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no such dataset folder"):
        open_dataset(tmp_path / "nothing")
    (tmp_path / "nothing.partial-123").mkdir()
    with pytest.raises(DatasetError, match="interrupted"):
        open_dataset(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match="no manifest.json"):
        open_dataset(tmp_path / "empty")
    rng = np.random.default_rng(4)
    trials, windows = tiny_tables({"a": 2}, {"a": "train"})
    out = write_store(tmp_path / "ds", trials=trials, windows=windows, arrays=tiny_arrays(2, rng), stats=STATS)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["version"] = 99
    (out / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match="version 99"):
        open_dataset(out)
    manifest["version"] = 1
    manifest["format"] = "something-else"
    (out / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match="format 'something-else'"):
        open_dataset(out)
    manifest["format"] = "tactilecli-dataset"
    (out / "manifest.json").write_text(json.dumps(manifest))
    np.save(out / "wrench.npy", np.zeros((1, 50, 6), np.float32))
    with pytest.raises(DatasetError, match="wrench.npy: shape \\[1, 50, 6\\]"):
        open_dataset(out)
    (out / "manifest.json").write_text("{ not json")
    with pytest.raises(DatasetError, match="not valid JSON"):
        open_dataset(out)
