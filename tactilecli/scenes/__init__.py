"""What drives a capture, above the drivers: the benchmark builder (``scenes.benchmark``) and the
manipulation task scenes around a Franka FR3 in MuJoCo (tasks, success checkers, a scripted
expert, demonstration recording and the task environment for closed-loop rollouts)."""

from __future__ import annotations

from tactilecli._lazy import lazy_exports

# Lazy re-exports (tactilecli._lazy): importing scenes.benchmark or scenes.tasks does not import
# MuJoCo until a name that needs it is used.
_EXPORTS: dict[str, str] = {
    "OBJECT_SETS": "tactilecli.scenes.tasks",
    "STRATEGIES": "tactilecli.scenes.tasks",
    "TASKS": "tactilecli.scenes.tasks",
    "EpisodeResult": "tactilecli.scenes.tasks",
    "Observation": "tactilecli.scenes.env",
    "SceneObject": "tactilecli.scenes.env",
    "TaskEnv": "tactilecli.scenes.env",
    "expected_strategy": "tactilecli.scenes.tasks",
    "make_env": "tactilecli.scenes.env",
    "record_demos": "tactilecli.scenes.record",
    "record_episode": "tactilecli.scenes.record",
}

__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
