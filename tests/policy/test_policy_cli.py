from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tactilecli.cli.main import app
from tactilecli.config import parse_sets
from tactilecli.errors import ConfigError
from tactilecli.seeds import parse_seeds
from tests.policy.conftest import TINY

runner = CliRunner()


def _tiny_sets(epochs: int = 1) -> list[str]:
    args: list[str] = []
    for section, values in TINY.items():
        for k, v in values.items():
            if section == "train" and k == "epochs":
                v = epochs
            args += ["--set", f"{section}.{k}={json.dumps(list(v) if isinstance(v, tuple) else v)}"]
    return args


@pytest.mark.slow
def test_train_policy_json(tmp_path: Path, demoset: Path) -> None:
    out = tmp_path / "run"
    res = runner.invoke(app, ["train-policy", str(demoset), "--context", "none", "--out", str(out), "--no-vibro",
                              "--seed", "2", "--json", *_tiny_sets()])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["kind"] == "train-policy" and doc["seed"] == 2 and len(doc["epochs"]) == 1
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["policy"]["model"]["use_vibro"] is False and cfg["policy"]["model"]["dim"] == 32
    again = runner.invoke(app, ["train-policy", str(demoset), "--context", "none", "--out", str(out), "--resume", "--json"])
    assert again.exit_code == 0 and json.loads(again.stdout)["epochs"] == doc["epochs"]  # finished: nothing to do


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--context", "tactile"], "--context tactile: needs --rep RUN"),
        (["--context", "none", "--preset", "huge"], "--preset 'huge'"),
        (["--context", "none", "--set", "model.dimm=3"], "override 'model.dimm': unknown model field"),
        (["--context", "none", "--set", "dim=3"], "override 'dim': expected section.field (section one of model, train)"),
        (["--context", "none", "--set", "dim"], "--set 'dim': expected section.field=value"),
        (["--context", "none", "--set", "model.dim=big"], "model.dim='big': expected an integer"),
    ],
)
def test_train_policy_errors(tmp_path: Path, demoset: Path, args: list[str], message: str) -> None:
    res = runner.invoke(app, ["train-policy", str(demoset), "--out", str(tmp_path / "r"), *args])
    assert res.exit_code == 1
    assert message in res.output


def test_train_policy_missing_dataset(tmp_path: Path) -> None:
    res = runner.invoke(app, ["train-policy", str(tmp_path / "nope"), "--context", "none", "--out", str(tmp_path / "r")])
    assert res.exit_code == 1 and "not a folder: expected a demonstration dataset" in res.output


def test_train_policy_refuses_only_failed_demos(tmp_path: Path, demoset: Path) -> None:
    import shutil

    import pandas as pd

    d = tmp_path / "d"
    shutil.copytree(demoset, d)
    seg = pd.read_parquet(d / "segments.parquet")
    seg["expert_success"] = False
    seg.to_parquet(d / "segments.parquet")
    res = runner.invoke(app, ["train-policy", str(d), "--context", "none", "--out", str(tmp_path / "r")])
    assert res.exit_code == 1 and "no successful demonstration segment" in res.output
    assert "Traceback" not in res.output


def test_evaluate_policy_errors(tmp_path: Path, oracle_run: Path) -> None:
    res = runner.invoke(app, ["evaluate-policy", str(tmp_path), "rearrange", "--episodes", "1"])
    assert res.exit_code == 1 and "config.json: missing: expected a policy run" in res.output
    res = runner.invoke(app, ["evaluate-policy", str(oracle_run), "pour", "--episodes", "1"])
    assert res.exit_code == 1 and "was trained on rearrange" in res.output
    res = runner.invoke(app, ["evaluate-policy", str(oracle_run), "rearrange", "--objects", "all"])
    assert res.exit_code == 1 and "--objects 'all': expected one of seen, unseen" in res.output  # a usage error
    assert "Traceback" not in res.output and "╭" not in res.output


def test_policy_experiment_errors(tmp_path: Path, demoset: Path) -> None:
    res = runner.invoke(app, ["policy-experiment", "rearrange", str(demoset), "--seeds", "3-1", "--out", str(tmp_path)])
    assert res.exit_code == 1 and "--seeds '3-1'" in res.output
    res = runner.invoke(app, ["policy-experiment", "rearrange", str(demoset), "--seeds", "0", "--out", str(tmp_path),
                              "--variants", "best"])
    assert res.exit_code == 1 and "--variants ['best']" in res.output


def test_parsers() -> None:
    assert parse_seeds("0-2,5") == [0, 1, 2, 5]
    assert parse_seeds("4") == [4]
    for bad in ("", "a", "-1", "2-1"):
        with pytest.raises(ConfigError, match="--seeds"):
            parse_seeds(bad)
    assert parse_sets(["model.dim=64", "train.lr=1e-3", "model.image_size=[64, 64]"]) == {
        "model.dim": 64, "model.image_size": [64, 64], "train.lr": 1e-3}


def test_evaluate_policy_reports_each_episode_and_progress_inside_it(tmp_path: Path, oracle_run: Path) -> None:
    import shutil

    from tactilecli.cli.policy import _episode_line
    from tactilecli.policy import evaluate_policy
    from tests.policy.test_policy_rollout import _factory

    run = tmp_path / "run"
    shutil.copytree(oracle_run, run)
    progress: list[tuple[float, str]] = []
    lines: list[str] = []
    doc = evaluate_policy(run, "rearrange", episodes=2, objects="seen", env_factory=_factory(tmp_path),
                          max_steps_per_object=40, strips=0,
                          on_progress=lambda done, total, status: progress.append((done, status)),
                          on_episode=lambda ep, rows: lines.append(_episode_line(ep, 2, rows)))
    assert len(lines) == 2 and lines[0].startswith("episode 1/2: ") and lines[1].startswith("episode 2/2: ")
    for ep, line in enumerate(lines):
        rows = [t for t in doc["trials"] if t["episode"] == ep]
        assert line.count(";") == len(rows) - 1  # one entry per object, on one line
        for r in rows:
            assert f"{r['object_id']} {r['expected_strategy']}>{r['executed_strategy'] or '-'}" in line
    inside = [(d, s) for d, s in progress if d != int(d)]
    assert inside and all(" object " in s and " step " in s for _d, s in inside)  # progress within episodes
    done = [d for d, _s in progress]
    assert done == sorted(done) and done[-1] == 2


def test_episode_line_names_the_failure_reason() -> None:
    from tactilecli.cli.policy import _episode_line

    rows = [{"object_id": "cup-01", "expected_strategy": "pour", "executed_strategy": "pour", "success": True,
             "decision_success": True, "reason": None},
            {"object_id": "jar-02", "expected_strategy": "tilt", "executed_strategy": None, "success": False,
             "decision_success": False, "reason": "simulation diverged (unstable contact)"}]
    assert _episode_line(2, 30, rows) == ("episode 3/30: cup-01 pour>pour ok; "
                                          "jar-02 tilt>- fail (simulation diverged (unstable contact))")


def test_report_on_a_policy_run_folder_shows_the_failures_per_episode(tmp_path: Path, oracle_run: Path) -> None:
    import shutil

    from tactilecli.policy import evaluate_policy
    from tests.policy.test_policy_rollout import _factory

    run = tmp_path / "run"
    shutil.copytree(oracle_run, run)  # a train-policy run folder: metrics.json (kind train-policy), model
    doc = evaluate_policy(run, "rearrange", episodes=2, objects="seen", env_factory=_factory(tmp_path),
                          max_steps_per_object=5, strips=0)  # 5 steps: objects are left unplaced
    failed = [t for t in doc["trials"] if not t["success"]]
    assert failed and all(t["reason"] for t in failed)
    res = runner.invoke(app, ["report", str(run), "--out", str(tmp_path / "rep"), "--format", "md", "--json"])
    assert res.exit_code == 0, res.output
    assert "policy" in json.loads(res.stdout)["sections"]
    md = (tmp_path / "rep" / "tables" / "policy-rearrange-episodes.md").read_text()
    for t in failed:
        assert f"| run / seen / {t['episode'] + 1} | {t['object_id']} |" in md and t["reason"] in md
    training = (tmp_path / "rep" / "tables" / "policy-training.md").read_text()
    assert "| run | oracle |" in training
