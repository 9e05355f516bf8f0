"""train-rep: real training steps on a tiny learnable store, files, presets, errors, the split."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from safetensors.numpy import load_file

from tactilecli.dataset import open_dataset
from tactilecli.errors import ConfigError, DatasetError
from tactilecli.features.normalizer import Normalizer
from tactilecli.train import resolve_config, train_rep
from tactilecli.train.data import build_index, collate, stratified_split
from tests.train.synth import make_dataset

FAST = {"epochs": 2}


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("rep") / "ds")


def test_run_files_and_metrics(store: Path, tmp_path: Path) -> None:
    seen: list[tuple[int, int | None, str]] = []
    res = train_rep(store, tmp_path / "run", preset="tiny", seed=3, overrides=FAST, on_progress=lambda *a: seen.append(a))
    run = tmp_path / "run"
    for name in ("config.json", "model.safetensors", "anchors.safetensors", "metrics.json",
                 "checkpoints/last.safetensors", "checkpoints/last.json"):
        assert (run / name).is_file(), name
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["kind"] == "train-rep" and [e["epoch"] for e in metrics["epochs"]] == [1, 2]
    for e in metrics["epochs"]:
        assert set(e) == {"epoch", "loss", "lr", "val_accuracy", "time_s"}
        assert set(e["val_accuracy"]) == {"content", "fill", "material", "rigidity", "mean"}
        assert np.isfinite(e["loss"])
    assert res["epochs"] == metrics["epochs"]
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["seed"] == 3 and cfg["preset"] == "tiny" and cfg["training"]["epochs"] == 2
    assert len(cfg["data"]["val_trials"]) == 5 and len(cfg["data"]["train_trials"]) == 19
    assert not set(cfg["data"]["val_trials"]) & set(cfg["data"]["train_trials"])
    anchors = load_file(str(run / "anchors.safetensors"))
    assert anchors["text.content"].shape == (4, 384) and anchors["text.rigidity"].shape == (2, 384)
    assert [s[0] for s in seen] == [1, 2] and seen[0][1] == 2 and "loss" in seen[0][2]
    # nothing pickled: every weight file is safetensors
    assert not list(run.rglob("*.pt")) and not list(run.rglob("*.pkl"))


def test_val_every_validates_every_nth_epoch_and_the_last(store: Path, tmp_path: Path) -> None:
    res = train_rep(store, tmp_path / "run", preset="tiny", overrides={"epochs": 5, "val_every": 2})
    means = [e["val_accuracy"]["mean"] for e in res["epochs"]]
    assert [m is not None for m in means] == [False, True, False, True, True]
    with pytest.raises(ConfigError, match="training.val_every 0"):
        train_rep(store, tmp_path / "bad", preset="tiny", overrides={"val_every": 0})


@pytest.mark.slow
def test_training_learns_the_tiny_world(store: Path, tmp_path: Path) -> None:
    """Real optimisation: the triplet loss falls and seen accuracy beats the majority class."""
    from tactilecli.evaluate import evaluate

    res = train_rep(store, tmp_path / "run", preset="tiny", overrides={"epochs": 12, "lr": 3e-3,
                                                                       "model.k": 6, "val_fraction": 0.0})
    losses = [e["loss"] for e in res["epochs"]]
    assert np.mean(losses[-3:]) < 0.7 * np.mean(losses[:2])
    doc = evaluate(tmp_path / "run", store, split="train")
    assert doc["accuracy"]["mean"] > doc["majority_baseline"]["mean"] + 0.15, doc["accuracy"]


def test_same_seed_same_weights(store: Path, tmp_path: Path) -> None:
    train_rep(store, tmp_path / "a", preset="tiny", seed=1, overrides={"epochs": 1})
    train_rep(store, tmp_path / "b", preset="tiny", seed=1, overrides={"epochs": 1})
    a = load_file(str(tmp_path / "a" / "model.safetensors"))
    b = load_file(str(tmp_path / "b" / "model.safetensors"))
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_ce_head_and_selection_variants_train(store: Path, tmp_path: Path) -> None:
    for i, ov in enumerate([{"model.head": "ce"},
                            {"model.selection": "mean_per_ep", "model.nograd_unselected": False},
                            {"model.modalities": ["vibro"]}]):
        res = train_rep(store, tmp_path / f"r{i}", preset="tiny", overrides={"epochs": 1, **ov})
        assert np.isfinite(res["epochs"][-1]["loss"])


def test_refuses_to_overwrite_and_checks_resume_config(store: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    train_rep(store, run, preset="tiny", overrides={"epochs": 1})
    with pytest.raises(ConfigError, match="already holds a run"):
        train_rep(store, run, preset="tiny", overrides={"epochs": 1})
    with pytest.raises(ConfigError, match="differs in training"):
        train_rep(store, run, preset="tiny", overrides={"epochs": 3, "lr": 0.5}, resume=True)
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not empty and holds no run"):
        train_rep(store, junk, preset="tiny", overrides={"epochs": 1})


def test_resume_a_finished_run_extends_it(store: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    train_rep(store, run, preset="tiny", overrides={"epochs": 1})
    res = train_rep(store, run, preset="tiny", overrides={"epochs": 1}, resume=True)
    assert [e["epoch"] for e in res["epochs"]] == [1]


@pytest.mark.parametrize(
    ("preset", "overrides", "match"),
    [
        ("gpu", None, "--preset 'gpu'"),
        ("tiny", {"epochz": 3}, "unknown training field"),
        ("tiny", {"model.depth": 3}, "unknown model field"),
        ("tiny", {"batch_size": 1}, "batch_size 1"),
        ("tiny", {"lr": 0}, "training.lr 0"),
        ("tiny", {"amp": "fp8"}, "training.amp 'fp8'"),
        ("tiny", {"val_fraction": 1.5}, "val_fraction 1.5"),
        ("tiny", {"model.norm": "batch"}, "per-sample norm"),
    ],
)
def test_config_errors(preset: str, overrides: dict | None, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        resolve_config(preset, overrides)


def test_paper_preset_is_the_paper() -> None:
    cfg = resolve_config("paper", None)
    m, t = cfg.model, cfg.training
    assert m.cnn_widths == (64, 128, 256, 512) and m.k == 18 and m.d_obj == 256
    assert (t.epochs, t.batch_size, t.lr, t.weight_decay, t.margin, t.noise_sigma) == (200, 32, 1e-4, 0.0, 0.2, 0.02)


def test_dataset_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no such dataset folder"):
        train_rep(tmp_path / "nope", tmp_path / "run", preset="tiny")
    only_seen = make_dataset(tmp_path / "seen", per_config={"seen": 1})
    with pytest.raises(DatasetError, match="no 'train' split"):
        train_rep(only_seen, tmp_path / "run", preset="tiny")


def test_collate_normalises_and_augments(store: Path) -> None:
    ds = open_dataset(store)
    idx = build_index(ds, ds.split("train"))
    assert all((e >= 0).all() for e in idx.ep)  # transit windows dropped by default
    norm = Normalizer.from_stats(ds.stats)
    import torch

    plain = collate(idx, [0, 1], norm)
    assert plain["mel"].shape[1:] == (2, 64, 69) and plain["window_valid"].sum() == plain["mel"].shape[0]
    assert abs(float(plain["mel"].mean())) < 1.0
    aug = collate(idx, [0, 1], norm, augment=True, generator=torch.Generator().manual_seed(0))
    dropped = (aug["mel"] == 0) & (plain["mel"] != 0)
    assert dropped.any()  # time segments / mel stripes set to the (normalised) mean
    noise = (aug["wrench"] - plain["wrench"]).std()
    assert 0.015 < float(noise) < 0.025  # sigma 0.02 on normalised force


@given(st.lists(st.integers(0, 5), min_size=2, max_size=80), st.integers(0, 2**16))
def test_stratified_split_properties(keys: list[int], seed: int) -> None:
    tuples = [(k,) for k in keys]
    train, val = stratified_split(tuples, 0.2, seed)
    assert sorted(train + val) == list(range(len(keys)))
    groups = {k: [i for i, kk in enumerate(keys) if kk == k] for k in set(keys)}
    for members in groups.values():
        assert any(i in train for i in members)  # a configuration always keeps a training trial
    want = round(0.2 * len(keys))
    assert len(val) <= want
    assert len(val) == min(want, sum(len(m) - 1 for m in groups.values()))
    assert stratified_split(tuples, 0.2, seed) == (train, val)


def test_select_noise_anneal_schedule_and_validation() -> None:
    from tactilecli.train.loop import _noise_scale

    assert [_noise_scale(0.0, e, 10) for e in (0, 5, 9)] == [1.0, 1.0, 1.0]
    assert [round(_noise_scale(0.5, e, 10), 6) for e in (0, 1, 4, 5, 9)] == [1.0, 0.8, 0.2, 0.0, 0.0]
    t = resolve_config("cpu", {"training.select_noise_anneal": 0.25}).training
    assert t.select_noise_anneal == 0.25
    with pytest.raises(ConfigError, match="select_noise_anneal 1.5"):
        resolve_config("cpu", {"select_noise_anneal": 1.5})


def test_cpu_preset_uses_the_measured_configuration() -> None:
    cfg = resolve_config("cpu", None)
    m, t = cfg.model, cfg.training
    assert m.modalities == ("vibro",) and m.vibro_encoder == "bands" and m.select_noise == 0.0 and t.object_anchored
    assert t.epochs == 150
    m = resolve_config("cpu", {"model.modalities": ["vibro", "force", "velocity"]}).model
    assert m.modalities == ("vibro", "force", "velocity") and m.norm == "group"


def test_windows_per_ep_draws_that_many_per_ep_in_time_order(tmp_path) -> None:
    import numpy as np
    import torch

    from tactilecli.dataset import open_dataset
    from tactilecli.train.data import build_index, collate
    from tests.train.synth import make_dataset

    ds = open_dataset(make_dataset(tmp_path / "ds", per_config={"train": 1}, windows_per_ep=5))
    index = build_index(ds, ds.split("train"))
    norm = Normalizer.from_stats(ds.stats)
    g = torch.Generator().manual_seed(0)
    batch = collate(index, [0, 1], norm, windows_per_ep=2, generator=g)
    assert batch["window_valid"].sum(1).tolist() == [12, 12]
    for i in range(2):
        ep = batch["ep"][i][batch["window_valid"][i]]
        assert torch.bincount(ep, minlength=6).tolist() == [2] * 6
        end = batch["end_s"][i][batch["window_valid"][i]]
        assert bool((end[1:] > end[:-1]).all())  # time order kept
    again = collate(index, [0, 1], norm, windows_per_ep=2, generator=torch.Generator().manual_seed(1))
    assert not torch.equal(again["end_s"], batch["end_s"])  # another draw, another view
    full = collate(index, [0], norm)
    assert int(full["window_valid"].sum()) == len(index.rows[0]) == 30
    np.testing.assert_array_equal(collate(index, [0], norm, windows_per_ep=9)["end_s"].numpy(), full["end_s"].numpy())


def test_train_rep_cli_set_overrides_any_field(tmp_path) -> None:
    """`train-rep --set FIELD=VALUE` reaches any model or training field; bad ones are one line."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    from tests.train.synth import make_dataset

    exe = str(Path(sys.executable).with_name("tactilecli"))
    ds = make_dataset(tmp_path / "ds", per_config={"train": 2, "seen": 1, "unseen": 1}, windows_per_ep=2)
    r = subprocess.run([exe, "train-rep", str(ds), "-o", str(tmp_path / "run"), "--preset", "tiny",
                        "--set", "model.k=6", "--set", "model.ep_quota=true", "--set", "model.slot_projection=per_ep",
                        "--set", "windows_per_ep=1", "--json"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["model"]["k"] == 6 and cfg["model"]["ep_quota"] is True and cfg["model"]["slot_projection"] == "per_ep"
    assert cfg["training"]["windows_per_ep"] == 1
    for bad, says in ((["--set", "model.k"], "expected section.field=value"),
                      (["--set", "model.nope=1"], "unknown model field"),
                      (["--set", "model.k=many"], "model.k='many': expected an integer"),
                      (["--set", "optim.lr=1"], "unknown section 'optim'"),
                      (["--set", "model.k=5", "--set", "model.ep_quota=true"], "multiple of the 6 EPs")):
        r = subprocess.run([exe, "train-rep", str(ds), "-o", str(tmp_path / "bad"), "--preset", "tiny", *bad],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 1 and says in r.stderr and "Traceback" not in r.stderr, (bad, r.stderr)
