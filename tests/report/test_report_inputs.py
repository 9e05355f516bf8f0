"""Inputs of a report: what is accepted, and one clear line (exit 1) for everything that is not."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tactilecli.cli.main import app
from tactilecli.errors import ConfigError
from tactilecli.report import build_report
from tactilecli.report._inputs import load_inputs

from ._inputs_factory import write_experiment, write_json, write_run

runner = CliRunner()


def _cli_error(args: list[str]) -> str:
    result = runner.invoke(app, args)
    assert result.exit_code == 1, result.output
    return result.output


def test_run_folder_and_loose_files_are_read(tmp_path: Path) -> None:
    run = write_run(tmp_path / "ours" / "seed3", seed=3)
    loaded = load_inputs([run])
    (r,) = loaded.runs
    assert (r.label, r.seed) == ("ours", 3)
    assert sorted(r.evals) == ["seen", "unseen"]
    assert sorted(r.decodes) == [("paraphrases", "seen"), ("paraphrases", "unseen"), ("strict", "seen"), ("strict", "unseen")]
    assert sorted(r.streams) == ["seen", "unseen"] and r.metrics["kind"] == "train-rep"
    # single files of the same run are merged into one run
    loose = load_inputs([run / "eval" / "seen.json", run / "stream" / "unseen.json"])
    (lr,) = loose.runs
    assert lr.path == run and list(lr.evals) == ["seen"] and list(lr.streams) == ["unseen"]


def test_experiment_reads_its_seed_runs_under_their_own_label(tmp_path: Path) -> None:
    exp = write_experiment(tmp_path / "exp", suite="selection", variants=("ours", "mean_all"), seeds=(0, 1), runs=True)
    loaded = load_inputs([exp])
    (e,) = loaded.experiments
    assert e.suite == "selection"
    assert sorted({r.label for r in e.runs}) == ["selection/mean_all", "selection/ours"]
    assert sorted(r.seed for r in e.runs if r.label == "selection/ours") == [0, 1]
    # experiment.json given directly is the same input
    assert load_inputs([exp / "experiment.json"]).experiments[0].suite == "selection"


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda p: p / "missing", "no such file or directory"),
        (lambda p: (p / "empty").mkdir() or p / "empty", "not a tactilecli run or experiment"),
        (lambda p: (p / "x.json").write_text("{not json") and p / "x.json", r"not valid JSON \(line 1"),
        (lambda p: (p / "x.json").write_bytes(b"\xff\xfe\x00") and p / "x.json", "not a JSON file"),
        (lambda p: write_json(p / "x.json", [1, 2]), "a JSON list, expected an object"),
        (lambda p: write_json(p / "x.json", {"kind": "banana"}), "field 'kind' is 'banana'"),
        (lambda p: write_json(p / "x.json", {"epochs": []}), "field 'kind' is None"),
    ],
)
def test_bad_input_is_one_clear_error(tmp_path: Path, make, match: str) -> None:  # type: ignore[no-untyped-def]
    path = make(tmp_path)
    with pytest.raises(ConfigError, match=match):
        load_inputs([path])
    out = _cli_error(["report", str(path), "--out", str(tmp_path / "rep")])
    assert "error:" in out and str(path.name) in out


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d["accuracy"].update(content=1.7), r"\$\.accuracy\.content: 1\.7 is greater than the maximum of 1"),
        (lambda d: d.pop("split"), "'split' is a required property"),
        (lambda d: d["accuracy"].clear(), r"\$\.accuracy"),
        (lambda d: d["confusion"]["fill"].update(matrix=[[1, -2]]), r"\$\.confusion\.fill\.matrix\[0\]\[1\]"),
        (lambda d: d.update(kind="decode"), "field 'kind' is 'decode', expected 'evaluation'"),
    ],
)
def test_schema_mismatch_names_the_field(tmp_path: Path, mutate, match: str) -> None:  # type: ignore[no-untyped-def]
    run = write_run(tmp_path / "run")
    doc = json.loads((run / "eval" / "seen.json").read_text())
    mutate(doc)
    write_json(run / "eval" / "seen.json", doc)
    with pytest.raises(ConfigError, match=match) as info:
        build_report([run], tmp_path / "rep")
    assert "seen.json" in str(info.value) and "\n" not in str(info.value)
    assert "seen.json" in _cli_error(["report", str(run), "--out", str(tmp_path / "rep")])


def test_bad_stream_experiment_rollout_and_parquet(tmp_path: Path) -> None:
    run = write_run(tmp_path / "run", rollouts=True)
    write_json(run / "stream" / "seen.json", {"kind": "stream", "split": "seen", "points": []})
    with pytest.raises(ConfigError, match=r"stream[/\\]seen.json: \$\.points: \[\] should be non-empty"):
        load_inputs([run])
    (run / "stream" / "seen.json").unlink()
    roll = next((run / "rollouts").glob("*.json"))
    doc = json.loads(roll.read_text())
    doc["decision"] = {"success": 3}
    write_json(roll, doc)
    with pytest.raises(ConfigError, match=r"\$\.decision: 'total' is a required property"):
        load_inputs([run])
    exp = write_experiment(tmp_path / "exp")
    doc = json.loads((exp / "experiment.json").read_text())
    doc["variants"] = []
    write_json(exp / "experiment.json", doc)
    with pytest.raises(ConfigError, match=r"experiment.json: \$\.variants: \[\] should be non-empty"):
        load_inputs([exp])
    bad = tmp_path / "r2" / "embed" / "seen.parquet"
    bad.parent.mkdir(parents=True)
    bad.write_bytes(b"PAR1 not really")
    with pytest.raises(ConfigError, match="seen.parquet: not a Parquet file"):
        load_inputs([tmp_path / "r2"])
    assert "not a Parquet file" in _cli_error(["report", str(bad), "--out", str(tmp_path / "rep")])


def test_out_must_be_a_folder_and_format_known(tmp_path: Path) -> None:
    run = write_run(tmp_path / "run")
    (tmp_path / "file").write_text("x")
    assert "exists and is not a folder" in _cli_error(["report", str(run), "--out", str(tmp_path / "file")])
    with pytest.raises(ConfigError, match="--format 'pdf'"):
        build_report([run], tmp_path / "rep", fmt="pdf")
    with pytest.raises(ConfigError, match="no INPUT given"):
        build_report([], tmp_path / "rep")
