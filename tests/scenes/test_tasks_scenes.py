"""Task definitions: the paper's strategies, object pools (seen / unseen), episode sampling."""

from __future__ import annotations

import numpy as np
import pytest

from tactilecli.errors import ConfigError
from tactilecli.scenes._spec import SceneObjectSpec
from tactilecli.scenes.tasks import (
    STRATEGIES,
    TASKS,
    expected_strategy,
    object_pool,
    sample_objects,
    task_spec,
)


def _spec(content: str, rigidity: str, fill: str = "half") -> SceneObjectSpec:
    return SceneObjectSpec("x", 0.03, 0.12, 0.05, "plastic", rigidity, content, "empty" if content == "empty" else fill,
                           0.0 if content == "empty" else 0.3, "x")


@pytest.mark.parametrize(("content", "rigidity", "strategy"), [
    ("empty", "rigid", "top_recycle"), ("empty", "deformable", "top_recycle"),
    ("liquid", "rigid", "top_liquid"), ("granular", "rigid", "top_granular"), ("solid", "rigid", "top_solid"),
    ("liquid", "deformable", "side_liquid"), ("granular", "deformable", "side_granular"),
    ("solid", "deformable", "side_solid"),
])
def test_rearrange_strategy_from_hidden_properties(content: str, rigidity: str, strategy: str) -> None:
    assert expected_strategy("rearrange", _spec(content, rigidity)) == strategy
    assert strategy in STRATEGIES["rearrange"]


def test_seven_rearrange_strategies_and_other_tasks() -> None:
    assert len(STRATEGIES["rearrange"]) == 7
    assert expected_strategy("pour", _spec("empty", "rigid")) == "top_recycle"
    assert expected_strategy("pour", _spec("liquid", "rigid")) == "side_pour_recycle"
    assert expected_strategy("open-box", _spec("solid", "rigid", "full")) == "open"
    assert expected_strategy("open-box", _spec("empty", "rigid")) == "skip"


@pytest.mark.parametrize("task", TASKS)
def test_pools_are_world_objects_that_fit_the_gripper(task: str) -> None:
    for objects in ("seen", "unseen"):
        pool = object_pool(task, objects)
        assert pool
        for spec in pool:
            assert spec.source is not None and spec.source.object_id == spec.object_id.split(":")[0]
            assert spec.content == spec.source.content and spec.fill == spec.source.fill
            assert spec.mass_kg == pytest.approx(spec.source.empty_mass_kg + spec.source.content_mass_kg)
            if spec.shape == "cylinder":
                assert 2 * spec.radius_m <= 0.072


def test_unseen_is_new_instances_or_new_contents() -> None:
    for task in ("rearrange", "rearrange-coffee", "pour"):
        seen = {s.object_id for s in object_pool(task, "seen")}
        seen_containers = {i.split(":")[0] for i in seen}
        for spec in object_pool(task, "unseen"):
            assert spec.object_id not in seen  # never a (container, contents) of the demonstrations
            container = spec.object_id.split(":")[0]
            assert container not in seen_containers or spec.object_id not in seen


def test_identical_looking_objects_share_appearance() -> None:
    coffee = object_pool("rearrange-coffee", "seen")
    assert len({s.visual_key for s in coffee}) == 1
    assert len({(s.radius_m, s.height_m) for s in coffee}) == 1
    assert len({s.rgba() for s in coffee}) == 1
    assert len({(s.rigidity, s.content) for s in coffee}) > 2  # hidden properties differ


def test_sampling_is_deterministic_and_objects_do_not_overlap() -> None:
    for task in TASKS:
        a = sample_objects(task, "seen", np.random.default_rng(7))
        b = sample_objects(task, "seen", np.random.default_rng(7))
        assert [s.object_id for s, _, _ in a] == [s.object_id for s, _, _ in b]
        assert all(np.allclose(x, y) for (_, x, _), (_, y, _) in zip(a, b))
        assert len(a) == task_spec(task).n_objects
        for i in range(len(a)):
            for j in range(i + 1, len(a)):
                gap = np.linalg.norm(a[i][1][:2] - a[j][1][:2]) - a[i][0].radius_m - a[j][0].radius_m
                assert gap > (0.03 if task == "open-box" else 0.05)


def test_open_box_has_exactly_one_heavy_box() -> None:
    for seed in range(5):
        boxes = sample_objects("open-box", "seen", np.random.default_rng(seed))
        assert sum(s.content != "empty" for s, _, _ in boxes) == 1
        assert len({s.visual_key for s, _, _ in boxes}) == 1


def test_bad_task_and_object_set_are_refused() -> None:
    with pytest.raises(ConfigError, match="task 'stack'"):
        task_spec("stack")
    with pytest.raises(ConfigError, match="--objects 'both'"):
        object_pool("rearrange", "both")
