"""The rollout loop in the real task scene (tactilecli.scenes), with a small trained policy."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import pytest
from PIL import Image

from tactilecli.policy import evaluate_policy
from tests.conftest import IN_CI


def _scenes_available() -> bool:
    return importlib.util.find_spec("tactilecli.scenes.env") is not None


@pytest.mark.slow
def test_rollout_in_the_rearrange_scene(tmp_path: Path, oracle_run: Path) -> None:
    if not _scenes_available():
        if IN_CI:
            pytest.fail("tactilecli.scenes is missing; CI=true, so this is a failure")
        pytest.skip("tactilecli.scenes (the task scenes) is not in this tree yet")
    run = tmp_path / "run"
    shutil.copytree(oracle_run, run)
    doc = evaluate_policy(run, "rearrange", episodes=1, objects="unseen", max_steps_per_object=6, strips=1)
    assert doc["kind"] == "policy-evaluation" and doc["objects"] == "unseen"
    n = doc["decision"]["total"]
    assert n >= 1 and doc["overall"]["total"] == n
    assert sum(b["decision"]["total"] for b in doc["per_strategy"].values()) == n
    assert all(t["steps"] <= 6 for t in doc["trials"])
    assert all(t["reason"] for t in doc["trials"])  # the scene says why each object did or did not succeed
    img = Image.open(run / doc["strips"][0])
    assert img.size[1] == 48 and img.mode == "RGB"


@pytest.mark.slow
def test_recorded_demos_to_rollout(tmp_path: Path) -> None:
    """The real pipeline: record_demos -> ingest_demos -> train_policy -> evaluate_policy (pour)."""
    if not _scenes_available():
        if IN_CI:
            pytest.fail("tactilecli.scenes is missing; CI=true, so this is a failure")
        pytest.skip("tactilecli.scenes (the task scenes) is not in this tree yet")
    from tactilecli.dataset.demos import ingest_demos
    from tactilecli.policy import open_demos, train_policy
    from tactilecli.scenes import record_demos
    from tests.policy.conftest import TINY

    record_demos("pour", tmp_path / "raw", episodes=2, objects="seen", seed=3, image_size=(32, 32))
    ingest_demos(tmp_path / "raw", tmp_path / "demos")
    demos = open_demos(tmp_path / "demos")
    assert demos.image_size == (32, 32) and len(demos.segments) == 2
    metrics = train_policy(tmp_path / "demos", tmp_path / "run", context="oracle", overrides=TINY)
    assert len(metrics["epochs"]) == 2
    doc = evaluate_policy(tmp_path / "run", "pour", episodes=1, objects="unseen", max_steps_per_object=10)
    assert doc["task"] == "pour" and doc["decision"]["total"] == 1
    assert (tmp_path / "run" / "rollouts" / "pour-unseen.json").is_file()
    assert (tmp_path / "run" / doc["strips"][0]).is_file()
