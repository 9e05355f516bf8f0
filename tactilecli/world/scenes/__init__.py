"""Manipulation task scenes around a Franka FR3 in MuJoCo: tasks, success checkers, a scripted
expert, demonstration recording and the task environment for closed-loop rollouts."""

from tactilecli.world.scenes.env import Observation, SceneObject, TaskEnv, make_env
from tactilecli.world.scenes.record import record_demos, record_episode
from tactilecli.world.scenes.tasks import OBJECT_SETS, STRATEGIES, TASKS, EpisodeResult, expected_strategy

__all__ = [
    "OBJECT_SETS",
    "STRATEGIES",
    "TASKS",
    "EpisodeResult",
    "Observation",
    "SceneObject",
    "TaskEnv",
    "expected_strategy",
    "make_env",
    "record_demos",
    "record_episode",
]
