from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from tactilecli.errors import ConfigError, ModelError
from tactilecli.policy import PolicyRunner, evaluate_policy, load_policy, train_policy
from tactilecli.policy.context import RepRun
from tests.policy.conftest import OBJECTS, TINY
from tests.policy.scene_double import DoubleEnv


def _factory(tmp_path: Path, made: list[DoubleEnv] | None = None, n_objects: int = 3):
    def make(task: str, *, objects: str, seed: int, image_size: tuple[int, int], n_mics: int) -> DoubleEnv:
        env = DoubleEnv(task, objects=objects, seed=seed, image_size=image_size, n_mics=n_mics, workdir=tmp_path,
                        n_objects=n_objects)
        if made is not None:
            made.append(env)
        return env
    return make


def test_evaluation_document_and_strips(tmp_path: Path, oracle_run: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(oracle_run, run)
    made: list[DoubleEnv] = []
    doc = evaluate_policy(run, "rearrange", episodes=2, objects="seen", env_factory=_factory(tmp_path, made),
                          max_steps_per_object=20, strips=1)
    path = run / "rollouts" / "rearrange-seen.json"
    assert json.loads(path.read_text()) == json.loads(json.dumps(doc))
    assert doc["kind"] == "policy-evaluation" and doc["context"] == "oracle" and doc["episodes"] == 2
    assert doc["decision"]["total"] == doc["overall"]["total"] == 6  # 2 episodes x 3 objects
    assert all(t["decision_success"] for t in doc["trials"] if t["success"])  # overall success needs the decision
    assert sum(v["decision"]["total"] for v in doc["per_strategy"].values()) == 6
    for block in [doc["decision"], doc["overall"]]:
        assert block["rate"] == pytest.approx(block["success"] / block["total"], abs=1e-4)
        lo, hi = block["ci95"]
        assert lo <= block["rate"] <= hi and 0.0 <= lo < hi <= 1.0
    truth = {o["object_id"]: {k: o[k] for k in ("content", "fill", "material", "rigidity")} for o in OBJECTS}
    assert all(t["inferred"] == truth[t["object_id"]] for t in doc["trials"])  # oracle: the true labels
    assert doc["strips"] == ["rollouts/rearrange-seen/episode0.png"]
    img = Image.open(run / doc["strips"][0])
    assert img.size == (4 * 48, 48)
    assert len(made) == 1 and made[0].closed  # one scene, reset per episode, closed at the end
    assert made[0].homed == 2  # the scripted return home before the second and third objects (last episode)
    assert made[0].explorations == []  # oracle explores nothing
    assert doc["chunk_ms"]["n"] > 0


def test_wilson_interval_reference_values() -> None:
    from tactilecli.policy.rollout import count_block, format_count, wilson_interval

    # Reference values (Wilson 1927; e.g. statsmodels proportion_confint(method="wilson")).
    assert wilson_interval(2, 6) == pytest.approx((0.0968, 0.7000), abs=1e-4)
    assert wilson_interval(0, 30) == pytest.approx((0.0, 0.1135), abs=1e-4)
    assert wilson_interval(30, 30) == pytest.approx((0.8865, 1.0), abs=1e-4)
    assert wilson_interval(0, 0) is None
    assert count_block(24, 30)["ci95"] == pytest.approx([0.6269, 0.9050], abs=1e-4)
    assert format_count(count_block(2, 6)) == "2/6 (0.33, 95% CI 0.10-0.70)"


def test_rollout_switches_objects_on_idle(tmp_path: Path, oracle_run: Path) -> None:
    policy = load_policy(oracle_run)
    runner = PolicyRunner(policy, idle_tolerance=1e9)  # every chunk counts as idle
    obs = SimpleNamespace(qpos=np.zeros(8, np.float32), ext=np.zeros((48, 48, 3), np.uint8),
                          wrist=np.zeros((48, 48, 3), np.uint8), mel=np.full((2, 64, 139), -40, np.float32))
    runner.reset(np.zeros(384, np.float32), np.zeros(3, np.float32))
    runner.act(obs)
    assert runner.idle
    run = tmp_path / "run"
    shutil.copytree(oracle_run, run)
    doc = evaluate_policy(run, "rearrange", episodes=1, objects="unseen", env_factory=_factory(tmp_path),
                          idle_tolerance=1e9)
    assert [t["steps"] for t in doc["trials"]] == [0, 0, 0]  # each object handed on at its first (idle) chunk
    assert (run / "rollouts" / "rearrange-unseen.json").is_file()


def test_chunking_and_temporal_ensembling(oracle_run: Path) -> None:
    policy = load_policy(oracle_run)
    obs = SimpleNamespace(qpos=np.zeros(8, np.float32), ext=np.zeros((48, 48, 3), np.uint8),
                          wrist=np.zeros((48, 48, 3), np.uint8), mel=np.full((2, 64, 139), -40, np.float32))
    runner = PolicyRunner(policy, idle_tolerance=0.0)
    runner.reset(np.zeros(384, np.float32), np.zeros(3, np.float32))
    n_exec = policy.config.model.n_action_steps
    for _ in range(n_exec + 1):
        a = runner.act(obs)
        assert a.shape == (8,) and np.all(np.isfinite(a))
    assert len(runner.chunk_times_ms) == 2  # one query per n_action_steps executed actions
    ens = PolicyRunner(policy, idle_tolerance=0.0, temporal_ensemble_coeff=0.01)
    ens.reset(np.zeros(384, np.float32), np.zeros(3, np.float32))
    first = ens.act(obs)
    chunk = policy.normalizer.unscale("action", ens._history[0][1])
    np.testing.assert_allclose(first, chunk[0], atol=1e-5)  # one prediction: the ensemble is that prediction
    for _ in range(4):
        ens.act(obs)
    assert len(ens.chunk_times_ms) == 5  # queried every step
    with pytest.raises(ModelError, match="object context of width 3: the policy expects 384"):
        ens.reset(np.zeros(3, np.float32), np.zeros(3, np.float32))


@pytest.mark.slow
def test_text_context_explores_with_favoured_eps_only(tmp_path: Path, demoset: Path, rep_run: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    run = tmp_path / "text"
    train_policy(demoset, run, context="text", rep=rep_run, overrides=TINY)
    calls: list[tuple[Path, list[str] | None]] = []

    def infer(self: RepRun, recording: Path, *, eps: list[str] | None, need: str) -> dict:
        calls.append((recording, eps))
        assert need == "pred" and recording.is_file()
        return {"pred": {"content": "empty", "fill": "empty", "material": "metal", "rigidity": "rigid"}}

    monkeypatch.setattr(RepRun, "infer", infer)
    made: list[DoubleEnv] = []
    doc = evaluate_policy(run, "rearrange", episodes=1, objects="seen", env_factory=_factory(tmp_path, made),
                          max_steps_per_object=5)
    assert doc["eps"] == ["squeeze", "shake"]
    assert [e for _, e in calls] == [["squeeze", "shake"]] * 3
    assert made[0].explorations == [(0, ("squeeze", "shake")), (1, ("squeeze", "shake")), (2, ("squeeze", "shake"))]
    # each exploration is removed once its context is inferred, and its folder at the end (they
    # were left in /tmp, 38 MB per object, until a rollout filled the disk)
    paths = made[0].exploration_paths
    assert len(set(paths)) == 3 and not any(p.exists() for p in paths) and not paths[0].parent.exists()
    # the decoded properties, not the labels, are what the policy saw
    assert all(t["inferred"]["content"] == "empty" for t in doc["trials"])


def test_evaluation_errors(tmp_path: Path, oracle_run: Path) -> None:
    f = _factory(tmp_path)
    with pytest.raises(ConfigError, match="--objects 'all'"):
        evaluate_policy(oracle_run, "rearrange", episodes=1, objects="all", env_factory=f)
    with pytest.raises(ConfigError, match="--episodes 0"):
        evaluate_policy(oracle_run, "rearrange", episodes=0, objects="seen", env_factory=f)
    with pytest.raises(ConfigError, match="TASK 'pour': the policy .* was trained on rearrange"):
        evaluate_policy(oracle_run, "pour", episodes=1, objects="seen", env_factory=f)
    with pytest.raises(ModelError, match="config.json: missing"):
        evaluate_policy(tmp_path / "none", "rearrange", episodes=1, objects="seen", env_factory=f)
