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


def test_a_stopped_set_keeps_the_tables_of_its_whole_seeds(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Seed 1's training fails after seed 0 is whole: seed 0's tables are on disk."""
    import tactilecli.evaluate.experiment as exp

    ds = make_dataset(tmp_path / "ds", per_config={"train": 2, "seen": 1, "unseen": 1}, windows_per_ep=2)
    real = exp._one

    def one(args: tuple) -> tuple:  # type: ignore[type-arg]
        if args[3] == 1:
            raise KeyboardInterrupt
        return real(args)

    monkeypatch.setattr(exp, "_one", one)
    out = tmp_path / "all"
    with pytest.raises(KeyboardInterrupt):
        exp.run_suites(ds, out, seeds=[0, 1], suites=("full", "ce"), preset="tiny", overrides={"epochs": 1})
    for suite in ("full", "ce"):
        doc = json.loads((out / suite / "experiment.json").read_text())
        jsonschema.validate(doc, SCHEMA)
        assert doc["seeds"] == [0] and all(set(v["per_seed"]) == {"0"} for v in doc["variants"])
        assert "over 1 seed(s) (0)" in (out / suite / "table.md").read_text()


def _doc(seeds: dict[str, float], *, preset: str = "cpu", overrides: dict | None = None) -> dict:  # type: ignore[type-arg]
    acc = {s: {"seen": {"content": v, "fill": v, "material": v, "rigidity": v, "mean": v}} for s, v in seeds.items()}
    return {"kind": "experiment", "suite": "full", "preset": preset, "dataset": "/d", "seeds": [int(s) for s in seeds],
            "splits": ["seen"], "variants": [{"name": "full", "label": "Ours", "run": "runs/full", "vocab": None,
                                              "overrides": overrides or {"epochs": 40}, "per_seed": acc,
                                              "summary": summarise(acc)}]}


def test_merge_joins_seeds_run_apart(tmp_path: Path) -> None:
    from tactilecli.evaluate import merge_experiments

    a, b = tmp_path / "a.json", tmp_path / "b"
    a.write_text(json.dumps(_doc({"0": 0.5, "1": 0.7})))
    b.mkdir()
    (b / "experiment.json").write_text(json.dumps(_doc({"2": 0.9, "1": 0.7})))  # seed 1 in both, equal
    docs = merge_experiments([a, b], tmp_path / "m")
    doc = json.loads((tmp_path / "m" / "experiment.json").read_text())
    jsonschema.validate(doc, SCHEMA)
    assert doc == docs["full"] and doc["seeds"] == [0, 1, 2]
    assert list(doc["variants"][0]["per_seed"]) == ["0", "1", "2"]
    assert doc["variants"][0]["summary"]["seen"]["mean"] == {"mean": pytest.approx(0.7), "std": pytest.approx(0.2)}
    assert [s["seeds"] for s in doc["sources"]] == [[0, 1], [2, 1]]
    assert "over 3 seed(s) (0, 1, 2)" in (tmp_path / "m" / "table.md").read_text()


@pytest.mark.parametrize(
    ("second", "message"),
    [
        (_doc({"1": 0.6}), "seed 1 of variant 'full' differs"),
        (_doc({"2": 0.6}, preset="paper"), "preset 'paper' differs from 'cpu'"),
        (_doc({"2": 0.6}, overrides={"epochs": 10}), "variants .* differ"),
        ({"kind": "run"}, "not an experiment document"),
    ],
)
def test_merge_refuses_documents_that_do_not_agree(tmp_path: Path, second: dict, message: str) -> None:  # type: ignore[type-arg]
    from tactilecli.evaluate import merge_experiments

    (tmp_path / "a.json").write_text(json.dumps(_doc({"0": 0.5, "1": 0.7})))
    (tmp_path / "b.json").write_text(json.dumps(second))
    with pytest.raises(ConfigError, match=message):
        merge_experiments([tmp_path / "a.json", tmp_path / "b.json"], tmp_path / "m")
    assert not (tmp_path / "m").exists()


def test_merge_cli_errors_are_one_line(tmp_path: Path) -> None:
    import subprocess
    import sys

    (tmp_path / "a.json").write_text(json.dumps(_doc({"0": 0.5})))
    for sub in ("set/x", "set/y"):  # an `experiment all` folder holding suite 'full' twice
        (tmp_path / sub).mkdir(parents=True)
        (tmp_path / sub / "experiment.json").write_text(json.dumps(_doc({"1": 0.5})))
    for args, message in (
        ([str(tmp_path / "a.json")], "1 input(s), expected at least two"),
        ([str(tmp_path / "a.json"), str(tmp_path / "nope")], "no such file or folder"),
        ([str(tmp_path / "a.json"), str(tmp_path / "set")], "a second document of suite 'full'"),
        ([str(tmp_path / "a.json"), str(tmp_path / "set" / "z")], "no such file or folder"),
        ([str(tmp_path / "a.json"), str(tmp_path / "set" / "..")], "no experiment.json here"),
    ):
        cli = Path(sys.executable).with_name("tactilecli")
        r = subprocess.run([str(cli), "experiment-merge", *args, "--out", str(tmp_path / "m")],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 1, r.stderr
        assert message in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
