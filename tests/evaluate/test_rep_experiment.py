"""Experiment suites: per-seed metrics, the mean ± sample-std table, the schema, resumability."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from tactilecli.errors import ConfigError
from tactilecli.evaluate import run_experiment, summarise, table_markdown
from tactilecli.schemas import load_schema
from tactilecli.seeds import check_seeds, parse_seeds
from tests.train.synth import make_dataset

SCHEMA = load_schema("metrics")


def test_parse_seeds() -> None:
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("5,1,1") == [1, 5]
    for bad in ("", "a", "3-1", "-2"):
        with pytest.raises(ConfigError, match="--seeds"):
            parse_seeds(bad)


def test_library_functions_take_a_sequence_of_seeds() -> None:
    from tactilecli.policy.experiment import run_policy_experiment

    assert check_seeds([3, 1, 1]) == [1, 3] and check_seeds(range(2)) == [0, 1]
    for bad in ("0-7", [], [-1], [0.5], [True]):
        with pytest.raises(ConfigError, match="seeds"):
            check_seeds(bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="seeds '0-1': expected a sequence of ints"):
        run_experiment("full", "no-such-dataset", "out", seeds="0-1")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="seeds '0-1': expected a sequence of ints"):
        run_policy_experiment("pour", "no-such-dataset", "out", seeds="0-1")  # type: ignore[arg-type]


def test_summary_uses_sample_std_and_per_seed_means() -> None:
    per_seed = {"0": {"seen": {"content": 1.0, "fill": 0.5, "material": 0.5, "rigidity": 1.0, "mean": 0.75}},
                "1": {"seen": {"content": 0.5, "fill": 0.5, "material": 0.5, "rigidity": 0.5, "mean": 0.5}}}
    s = summarise(per_seed)["seen"]
    assert s["content"] == {"mean": 0.75, "std": pytest.approx(0.353553, rel=1e-5)}
    assert s["mean"]["std"] == pytest.approx(0.176777, rel=1e-5)
    one = summarise({"0": per_seed["0"]})["seen"]
    assert one["fill"]["std"] is None


@pytest.mark.slow
def test_vocab_suite_two_seeds(tmp_path: Path) -> None:
    ds = make_dataset(tmp_path / "ds", per_config={"train": 2, "seen": 1, "unseen": 1}, windows_per_ep=2)
    out = tmp_path / "exp"
    doc = run_experiment("vocab", ds, out, seeds=[0, 1], preset="tiny", overrides={"epochs": 1})
    jsonschema.validate(json.loads((out / "experiment.json").read_text()), SCHEMA)
    assert [v["name"] for v in doc["variants"]] == ["training", "paraphrases", "strict"]
    # one model per seed serves the three vocabularies
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["model"]
    assert sorted(p.name for p in (out / "runs" / "model").iterdir()) == ["seed0", "seed1"]
    for v in doc["variants"]:
        assert set(v["per_seed"]) == {"0", "1"} and set(v["per_seed"]["0"]) == {"seen", "unseen"}
    table = (out / "table.md").read_text()
    assert "| Training prompts (S) |" in table and "| Strict paraphrases (17) (U) |" in table and " ± " in table
    assert table == table_markdown(doc)
    # a second call reads the finished runs back instead of retraining
    mtime = (out / "runs" / "model" / "seed0" / "model.safetensors").stat().st_mtime_ns
    again = run_experiment("vocab", ds, out, seeds=[0, 1], preset="tiny", overrides={"epochs": 1})
    assert again["variants"] == doc["variants"]
    assert (out / "runs" / "model" / "seed0" / "model.safetensors").stat().st_mtime_ns == mtime


def test_unknown_suite_and_missing_splits(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="experiment 'everything'"):
        run_experiment("everything", tmp_path, tmp_path / "o", seeds=[0])
    ds = make_dataset(tmp_path / "ds", per_config={"train": 2}, windows_per_ep=1)
    with pytest.raises(ConfigError, match="no seen or unseen split"):
        run_experiment("full", ds, tmp_path / "o", seeds=[0], preset="tiny")


@pytest.mark.slow
def test_all_suites_train_each_configuration_once(tmp_path: Path) -> None:
    from tactilecli.evaluate import run_suites
    from tactilecli.report._inputs import load_inputs

    ds = make_dataset(tmp_path / "ds", per_config={"train": 2, "seen": 1, "unseen": 1}, windows_per_ep=2)
    out = tmp_path / "all"
    docs = run_suites(ds, out, seeds=[0], suites=("full", "ce", "vocab"), preset="tiny", overrides={"epochs": 1})
    assert list(docs) == ["full", "ce", "vocab"]
    # the full model is also the CE suite's "ours": three configurations, not four
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["ce-ce", "full-full", "vocab-model"]
    ce = json.loads((out / "ce" / "experiment.json").read_text())
    jsonschema.validate(ce, SCHEMA)
    assert [v["run"] for v in ce["variants"]] == ["../runs/full-full", "../runs/ce-ce"]
    assert ce["variants"][0]["per_seed"] == docs["full"]["variants"][0]["per_seed"]
    assert "| Ours (S) |" in (out / "ce" / "table.md").read_text()
    # the report finds each suite's runs through those fields
    inputs = load_inputs([out / "full", out / "ce"])
    assert sorted(r.label for e in inputs.experiments for r in e.runs) == ["ce/ce", "ce/ours", "full/full"]
    with pytest.raises(ConfigError, match="experiment 'nope'"):
        run_suites(ds, out, seeds=[0], suites=("nope",), preset="tiny")
