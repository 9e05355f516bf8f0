"""End to end: recordings written with the toolkit's writer -> ingest -> the store, checked."""

from __future__ import annotations

import json
import os
from pathlib import Path

import librosa
import numpy as np
import pytest

from tactilecli.dataset import ingest, open_dataset
from tactilecli.errors import DatasetError, RecordingError
from tactilecli.features.logmel import LogMelConfig

from .recordings import Spec, audio_signal, vector_signal, write


@pytest.mark.slow
def test_windows_features_and_labels_match_the_signals(tmp_path: Path) -> None:
    spec = Spec(duration_s=2.0, trial_id="cup")
    write(tmp_path / "cup.mcap", spec)
    summary = ingest([tmp_path / "cup.mcap"], tmp_path / "ds")
    assert summary["n_trials"] == 1 and summary["n_windows"] == 7 and not summary["up_to_date"]
    ds = open_dataset(tmp_path / "ds")
    assert ds.mel.shape == (7, 2, 64, 69) and ds.wrench.shape == (7, 50, 6) and ds.velocity.shape == (7, 50, 3)
    assert ds.manifest["sample_rates"] == {"audio": 44100, "wrench": 100.0, "velocity": 100.0}
    assert ds.manifest["samples_per_window"] == {"audio": 22050, "wrench": 50, "velocity": 50}
    assert ds.manifest["features"]["n_fft"] == 1024 and ds.manifest["features"]["mel_scale"] == "slaney"
    t = ds.trials.iloc[0]
    assert (t.trial_id, t.split, t.object_id, t.content, t.fill, t.material, t.rigidity) == (
        "cup", "train", "cup-0", "liquid", "half", "glass", "rigid")
    w = ds.windows
    assert w["valid"].all()
    np.testing.assert_allclose(w["start_s"], np.arange(7) * 0.25)
    np.testing.assert_allclose(w["end_s"], np.arange(7) * 0.25 + 0.5)
    # EP by window centre: swing [0.5, 1.2), shake [1.2, 1.9).
    assert list(w["ep"]) == ["transit", "swing", "swing", "swing", "shake", "shake", "shake"]
    assert list(w["ep_index"]) == [-1, 0, 0, 0, 1, 1, 1]
    # Mel equals librosa on the original signal, window by window.
    audio = audio_signal(spec).astype(np.float64) / 32768
    cfg = LogMelConfig()
    for k in (0, 3, 6):
        a = k * 11025
        for c in range(2):
            ref = librosa.power_to_db(
                librosa.feature.melspectrogram(y=audio[a:a + 22050, c], **cfg.librosa_kwargs()), top_db=None)
            assert np.abs(ds.mel[k, c] - ref).max() < 1e-3
    # Wrench rows: the 100 Hz samples in [start, end), i.e. messages k*25 .. k*25+49.
    _, wrench, twist = vector_signal(spec)
    for k in (0, 4, 6):
        np.testing.assert_allclose(ds.wrench[k], wrench[k * 25:k * 25 + 50], atol=1e-5)
        np.testing.assert_allclose(ds.velocity[k], twist[k * 25:k * 25 + 50, :3], atol=1e-6)
    # Statistics from the (only, train) split.
    assert ds.stats["split"] == "train"
    np.testing.assert_allclose(ds.stats["wrench"]["mean"], np.asarray(ds.wrench).reshape(-1, 6).mean(0), atol=1e-5)
    assert ds.stats["mel"]["mean"] == pytest.approx(float(np.asarray(ds.mel, np.float64).mean()), rel=1e-5)
    assert ds.manifest["sources"][0]["sha256"] == t.sha256 and len(t.sha256) == 64


def test_gap_windows_are_masked_not_stitched(tmp_path: Path) -> None:
    # Chunk 30 covers samples 30720..31743 (0.697-0.720 s): windows 1 ([0.25, 0.75)) and 2 ([0.5, 1.0)).
    write(tmp_path / "g.mcap", Spec(duration_s=2.0, drop_chunks=(30,), drop_wrench=(150, 160)))
    summary = ingest([tmp_path / "g.mcap"], tmp_path / "ds")
    ds = open_dataset(tmp_path / "ds")
    valid = list(ds.windows["valid"])
    # The wrench gap (no messages 1.50-1.59 s) hits windows 5 and 6, not 4 ([1.0, 1.5): rows up to 1.49 s).
    assert valid == [True, False, False, True, True, False, False]
    assert summary["streams"]["audio"]["gaps"] == 1 and summary["streams"]["wrench"]["gaps"] == 1
    assert any("1 gaps" in line for line in summary["warnings"])
    # Stats only use valid windows.
    assert ds.stats["count"]["wrench"] == 3 * 50


def write_benchmark(root: Path) -> Path:
    splits = {"train": [], "seen": [], "unseen": []}
    for i, sp in enumerate(["train", "train", "seen", "unseen"]):
        rel = f"{sp}/t{i}.mcap"
        (root / sp).mkdir(parents=True, exist_ok=True)
        labels = {"object_id": f"o{i}", "content": "solid", "fill": "full", "material": "metal"}  # no rigidity
        write(root / rel, Spec(duration_s=1.0, seed=i, trial_id=f"t{i}", labels=labels, channels=1))
        splits[sp].append(rel)
    (root / "benchmark.json").write_text(json.dumps(
        {"format": "tactilecli-benchmark", "version": 1, "preset": "small", "splits": splits}))
    return root


def test_benchmark_splits_up_to_date_and_rebuild(tmp_path: Path) -> None:
    bench = write_benchmark(tmp_path / "bench")
    out = tmp_path / "ds"
    s1 = ingest([bench], out)
    ds = open_dataset(out)
    assert ds.split("train") == ["t0", "t1"] and ds.split("seen") == ["t2"] and ds.split("unseen") == ["t3"]
    assert s1["splits"] == {"train": 2, "seen": 1, "unseen": 1}
    assert ds.trials["rigidity"].isna().all()
    assert ds.stats["count"]["wrench"] == 2 * 3 * 50  # train only: 2 trials x 3 windows
    before = (out / "mel.npy").stat().st_mtime_ns
    s2 = ingest([bench], out)
    assert s2["up_to_date"] and (out / "mel.npy").stat().st_mtime_ns == before
    # Changed options or changed bytes: rebuilt.
    s3 = ingest([bench], out, hop_s=0.5)
    assert not s3["up_to_date"] and s3["n_windows"] == 4 * 2
    write(bench / "seen" / "t2.mcap", Spec(duration_s=1.5, seed=9, trial_id="t2", channels=1))
    s4 = ingest([bench], out, hop_s=0.5)
    assert not s4["up_to_date"] and s4["n_windows"] == 2 + 2 + 3 + 2
    # --split on a benchmark folder picks that split only.
    s5 = ingest([bench], tmp_path / "unseen", split="unseen")
    assert s5["n_trials"] == 1 and s5["splits"] == {"unseen": 1}
    with pytest.raises(DatasetError, match="--split 'val': not in .*benchmark.json .splits there: train, seen, unseen"):
        ingest([bench], tmp_path / "x", split="val")


def test_folder_search_and_split_option(tmp_path: Path) -> None:
    (tmp_path / "in" / "deep").mkdir(parents=True)
    write(tmp_path / "in" / "a.mcap", Spec(duration_s=1.0, trial_id="a"))
    write(tmp_path / "in" / "deep" / "b.mcap", Spec(duration_s=1.0, trial_id=None, seed=2))
    (tmp_path / "in" / "notes.txt").write_text("not a recording")
    s = ingest([tmp_path / "in"], tmp_path / "ds", split="seen")
    ds = open_dataset(tmp_path / "ds")
    assert list(ds.trials["trial_id"]) == ["a", "b"]  # b: no trial metadata -> file stem
    assert set(ds.trials["split"]) == {"seen"} and s["splits"] == {"seen": 2}
    assert ds.stats["split"] is None  # no train split: statistics over everything


def test_failed_ingest_leaves_no_finished_looking_folder(tmp_path: Path) -> None:
    write(tmp_path / "a.mcap", Spec(duration_s=1.0, trial_id="a"))
    write(tmp_path / "b.mcap", Spec(duration_s=1.0, trial_id="b", wrench_nan_at=20))
    with pytest.raises(RecordingError, match="b.mcap: wrench on /franka/ee_wrench holds nan in fx at t=0.200 s"):
        ingest([tmp_path / "a.mcap", tmp_path / "b.mcap"], tmp_path / "ds")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mcap", "b.mcap"]


def test_duplicate_trial_ids_and_mixed_mics(tmp_path: Path) -> None:
    write(tmp_path / "a.mcap", Spec(duration_s=1.0, trial_id="same"))
    write(tmp_path / "b.mcap", Spec(duration_s=1.0, trial_id="same"))
    with pytest.raises(DatasetError, match="trial id 'same' is also the id of .*a.mcap"):
        ingest([tmp_path / "a.mcap", tmp_path / "b.mcap"], tmp_path / "ds")
    write(tmp_path / "c.mcap", Spec(duration_s=1.0, trial_id="c", channels=1))
    with pytest.raises(DatasetError, match="c.mcap: audio 44100 Hz with 1 mics, but .*a.mcap has 44100 Hz with 2 mics"):
        ingest([tmp_path / "a.mcap", tmp_path / "c.mcap"], tmp_path / "ds")


def test_short_recording_gives_a_trial_without_windows(tmp_path: Path) -> None:
    write(tmp_path / "s.mcap", Spec(duration_s=0.3, eps=[]))
    write(tmp_path / "l.mcap", Spec(duration_s=1.0, trial_id="l"))
    s = ingest([tmp_path / "s.mcap", tmp_path / "l.mcap"], tmp_path / "ds")
    ds = open_dataset(tmp_path / "ds")
    assert list(ds.trials["n_windows"]) == [0, 3] and list(ds.trials["first_window"]) == [0, 0]
    assert ds.trial_slice("l") == slice(0, 3)
    assert any("shorter than one 0.5 s window" in w for w in s["warnings"])


@pytest.mark.slow
def test_parallel_jobs_give_identical_store(tmp_path: Path) -> None:
    for i in range(2):
        write(tmp_path / f"r{i}.mcap", Spec(duration_s=1.5, seed=i, trial_id=f"r{i}"))
    inputs = [tmp_path / f"r{i}.mcap" for i in range(2)]
    ingest(inputs, tmp_path / "one")
    ingest(inputs, tmp_path / "two", jobs=2)
    a, b = open_dataset(tmp_path / "one"), open_dataset(tmp_path / "two")
    np.testing.assert_array_equal(a.mel, b.mel)
    np.testing.assert_array_equal(a.wrench, b.wrench)
    assert a.windows.equals(b.windows) and a.stats == b.stats
    assert not [p for p in os.listdir(tmp_path) if "staging" in p or "partial" in p]
