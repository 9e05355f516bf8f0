from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tactilecli.errors import ConfigError
from tactilecli.policy import VARIANTS, run_policy_experiment
from tactilecli.policy.experiment import ORACLE_VISION, non_preset_settings, representation_of
from tactilecli.report.paper_numbers import match_context
from tests.policy.conftest import TINY
from tests.policy.scene_double import DoubleEnv


def test_the_paper_configurations() -> None:
    assert [v.name for v in VARIANTS] == ["none", "no-position", "tactile-vision", "tactile-vision-tactile",
                                          "text-vision", "text-vision-tactile", "oracle"]
    assert [v.vibro for v in VARIANTS] == [True, True, False, True, False, True, True]
    assert {v.name: v.label for v in VARIANTS}["tactile-vision-tactile"] == "Tactile context, vision + tactile"
    assert ORACLE_VISION not in VARIANTS  # not a paper row: run only when named


def test_oracle_vision_is_the_oracle_without_the_token(tmp_path: Path, demoset: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    from tactilecli.policy import experiment

    seen: list[dict] = []

    def captured(dataset, run, **kw):
        seen.append(kw)
        raise KeyboardInterrupt

    monkeypatch.setattr(experiment, "train_policy", captured)
    with pytest.raises(KeyboardInterrupt):
        run_policy_experiment("pour", demoset, tmp_path / "exp", seeds=[0], variants=["oracle-vision"], obs="state")
    (kw,) = seen
    assert kw["context"].value == "oracle" and kw["rep"] is None
    assert kw["overrides"]["model.use_vibro"] is False and kw["preset"] == "state"
    assert match_context("pour", "seen", "oracle", vibro=False) is None  # no paper row beside it


@pytest.mark.slow
def test_experiment_layout_and_reuse(tmp_path: Path, demoset: Path, rep_run: Path) -> None:
    made: list[DoubleEnv] = []

    def factory(task: str, **kw: object) -> DoubleEnv:
        env = DoubleEnv(task, workdir=tmp_path, **kw)  # type: ignore[arg-type]
        made.append(env)
        return env

    out = tmp_path / "exp"
    doc = run_policy_experiment("rearrange", demoset, out, seeds=[0, 1], rep=rep_run, episodes=1, overrides=TINY,
                                variants=["none", "oracle"], env_factory=factory)
    assert json.loads((out / "experiment.json").read_text()) == json.loads(json.dumps(doc))
    assert [v["name"] for v in doc["variants"]] == ["none", "oracle"]
    # what every run trained with, as --set keys
    assert doc["overrides"] == {f"{sec}.{k}": v for sec, fields in json.loads(json.dumps(TINY)).items()
                                for k, v in fields.items()}
    assert doc["settings"] == non_preset_settings("cpu", doc["overrides"]) and doc["settings"]
    for v in doc["variants"]:
        assert set(v["per_seed"]) == {"0", "1"}
        for split in ("seen", "unseen"):
            s = v["summary"][split]
            assert s["decision"]["total"] == 6  # 2 seeds x 1 episode x 3 objects
            assert s["decision"]["success"] == sum(v["per_seed"][k][split]["decision"]["success"] for k in ("0", "1"))
        for seed in (0, 1):
            assert (out / "runs" / v["name"] / f"seed{seed}" / "model.safetensors").is_file()
    table = (out / "table.md").read_text()
    assert "| Baseline w/o context |" in table and "| Oracle w/ GT text context |" in table
    assert "**Seen objects**" in table and "**Unseen objects**" in table
    n_envs = len(made)
    again = run_policy_experiment("rearrange", demoset, out, seeds=[0, 1], rep=rep_run, episodes=1, overrides=TINY,
                                  variants=["none", "oracle"], env_factory=factory)
    assert len(made) == n_envs  # finished runs and evaluations are reused, not redone
    assert again["variants"] == doc["variants"]


@pytest.mark.slow
def test_a_stopped_experiment_keeps_its_finished_rows(tmp_path: Path, demoset: Path, monkeypatch) -> None:
    import tactilecli.policy.experiment as experiment

    train = experiment.train_policy

    def stops_at_oracle(dataset, run, **kw):  # the session is cut off while the second row trains
        if kw["context"].value == "oracle":
            raise KeyboardInterrupt
        return train(dataset, run, **kw)

    monkeypatch.setattr(experiment, "train_policy", stops_at_oracle)
    out = tmp_path / "exp"
    with pytest.raises(KeyboardInterrupt):
        run_policy_experiment("rearrange", demoset, out, seeds=[0], episodes=1, overrides=TINY,
                              variants=["none", "oracle"],
                              env_factory=lambda task, **kw: DoubleEnv(task, workdir=tmp_path, **kw))
    doc = json.loads((out / "experiment.json").read_text())
    assert [v["name"] for v in doc["variants"]] == ["none"]
    assert doc["variants"][0]["summary"]["seen"]["decision"]["total"] == 3
    assert "| Baseline w/o context |" in (out / "table.md").read_text()


def test_experiment_errors(tmp_path: Path, demoset: Path) -> None:
    with pytest.raises(ConfigError, match="seeds \\[\\]: expected at least one seed"):
        run_policy_experiment("rearrange", demoset, tmp_path, seeds=[])
    with pytest.raises(ConfigError, match=r"--variants \['onehot'\]"):
        run_policy_experiment("rearrange", demoset, tmp_path, seeds=[0], variants=["onehot"])  # needs ce_rep


def test_non_preset_settings_keep_what_differs_from_the_preset() -> None:
    over = {"model.dim": 128, "model.vibro_widths": [8, 16, 32, 64], "train.qpos_noise_std": 0.3,
            "train.mel_dropout": 0.5, "train.epochs": 20, "model.obs": "state", "model.use_vibro": True}
    assert non_preset_settings("state", over) == {"train.epochs": 20, "train.mel_dropout": 0.5}
    assert non_preset_settings("state", {}) == {}
    assert non_preset_settings("cpu", {"train.qpos_noise_std": 0.3}) == {"train.qpos_noise_std": 0.3}


def test_the_experiment_records_which_representation_run_each_row_read(
        tmp_path: Path, demoset: Path, rep_run: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import hashlib
    import shutil

    from safetensors.numpy import save_file

    from tactilecli.jsonio import write_json
    from tactilecli.policy import experiment

    assert representation_of(rep_run)["weights_sha256"] is None  # a run without weights: no digest
    rep_run = Path(shutil.copytree(rep_run, tmp_path / "rep"))
    save_file({"w": np.arange(6, dtype=np.float32)}, str(rep_run / "model.safetensors"))

    def trained(dataset, run, **kw):  # what train_policy leaves: the run's config names its --rep
        write_json(Path(run) / "config.json", {"rep": str(Path(kw["rep"]).resolve()) if kw["rep"] else None})

    def evaluated(run, task, **kw):
        counts = {"success": 1, "total": 3, "rate": 1 / 3, "ci95": [0.06, 0.79]}
        return {"decision": counts, "overall": counts}

    monkeypatch.setattr(experiment, "train_policy", trained)
    monkeypatch.setattr(experiment, "evaluate_policy", evaluated)
    doc = run_policy_experiment("pour", demoset, tmp_path / "exp", seeds=[0, 1], rep=rep_run, obs="state",
                                variants=["tactile-vision", "oracle"])
    tactile, oracle = doc["variants"]
    assert oracle["representation"] is None  # the oracle's context reads no representation run
    rep = tactile["representation"]
    assert rep == representation_of(rep_run)
    cfg = json.loads((rep_run / "config.json").read_text())
    assert rep["run"] == str(rep_run.resolve()) and rep["preset"] == cfg.get("preset")
    assert rep["weights_sha256"] == hashlib.sha256((rep_run / "model.safetensors").read_bytes()).hexdigest()
    assert json.loads((tmp_path / "exp" / "experiment.json").read_text())["variants"][0]["representation"] == rep
