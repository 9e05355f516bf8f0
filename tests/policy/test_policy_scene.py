"""The rollout loop in the real task scene (tactilecli.world.scenes), with a small trained policy."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import pytest
from PIL import Image

from tactilecli.policy import evaluate_policy
from tests.conftest import IN_CI


def _scenes_available() -> bool:
    return importlib.util.find_spec("tactilecli.world.scenes.env") is not None


@pytest.mark.slow
def test_rollout_in_the_rearrange_scene(tmp_path: Path, oracle_run: Path) -> None:
    if not _scenes_available():
        if IN_CI:
            pytest.fail("tactilecli.world.scenes is missing; CI=true, so this is a failure")
        pytest.skip("tactilecli.world.scenes (the task scenes) is not in this tree yet")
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
