"""Run the scripted expert through a :class:`TaskEnv`: one plan per target object (a segment).

A segment is the expert's whole handling of one target object (approach, grasp, carry, place,
park in ``DONE_Q``) followed by ``idle_steps`` steps whose action repeats the last target, so a
policy learns to signal "done". Segments follow each other in the object order of the scene.
Between two segments a scripted move (:func:`return_home`, in no segment) takes the arm from
``DONE_Q`` back to ``HOME_Q``, so every segment starts in ``HOME_Q``: a state-only policy would
otherwise see the next object's start in the very posture where it learnt to idle. The policy
rollout runs the same move between objects. Open-box has one segment per box: for an empty box
the segment is idle (the paper's "no action").
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from tactilecli.scenes.build import HOME_Q
from tactilecli.scenes.env import Observation, TaskEnv
from tactilecli.scenes.expert import Expert
from tactilecli.scenes.tasks import expected_strategy

__all__ = ["Segment", "StepRecord", "expert_plan", "return_home", "run_expert"]


@dataclass(frozen=True)
class Segment:
    """One target object's part of an episode: steps [first, first + n)."""

    index: int
    object_index: int
    strategy: str
    first_step: int
    n_steps: int


@dataclass
class StepRecord:
    """What the recorder writes per step: the observation before the action, and the action."""

    step: int
    segment: int  # -1: the scripted return home between two segments
    obs: Observation
    action: np.ndarray
    target_xyz: np.ndarray
    audio: np.ndarray | None = None  # int16 (2940, n_mics) heard during this step


def expert_plan(expert: Expert, task: str, i: int, strategy: str) -> Iterator[np.ndarray]:
    """The expert's actions for object ``i`` under ``strategy``."""
    if task in ("rearrange", "rearrange-coffee"):
        grasp, place = strategy.split("_", 1)
        yield from expert.pick(i, grasp)
        yield from expert.place(i, grasp, place)
        yield from expert.park()
    elif task == "pour":
        if strategy == "side_pour_recycle":
            yield from expert.pick(i, "side")
            yield from expert.pour(i)
            yield from expert.place(i, "side", "recycle", upright=True)
        else:
            yield from expert.pick(i, "top")
            yield from expert.place(i, "top", "recycle")
        yield from expert.park()
    else:
        if strategy == "open":
            yield from expert.open_box(i)
            yield from expert.park()


def return_home(expert: Expert) -> Iterator[np.ndarray]:
    """The scripted move between two objects' segments: from wherever the arm is (``DONE_Q``
    after an expert segment), up, across and exactly into ``HOME_Q``; the gripper stays as it is.
    Nothing when the arm is there already (after an idle open-box segment)."""
    if float(np.max(np.abs(expert.q - np.asarray(HOME_Q)))) > 1e-4:
        yield from expert.home(HOME_Q)


def run_expert(env: TaskEnv, *, on_step: Callable[[StepRecord], None] | None = None,
               strategies: list[str] | None = None, action_noise_rad: float = 0.0,
               noise_seed: int = 0) -> list[Segment]:
    """Run one episode (``env`` already reset); ``strategies`` overrides the expert's choice
    per object (scripted bad episodes for tests).

    ``action_noise_rad`` > 0 executes each joint target with Gaussian noise of that std (the
    gripper width is left alone) while the recorded action stays the expert's clean one: the
    arm strays a little and the next clean targets bring it back, so a policy sees and learns
    recoveries (DART-style noise injection)."""
    sim = env._require()
    expert = Expert(sim)
    rng = np.random.default_rng(noise_seed)
    segments: list[Segment] = []
    obs = env._observe(None)
    step = 0

    def execute(actions: Iterator[np.ndarray], segment: int, i: int, noise: float) -> None:
        nonlocal obs, step
        for action in actions:
            if env.done:
                break
            rec = StepRecord(step, segment, obs, np.asarray(action, dtype=np.float64), sim.object_pose(i)[0])
            executed = np.array(action, dtype=np.float64)
            if noise > 0:
                executed[:7] += rng.normal(0.0, noise, 7)
            obs = env.step(executed)
            rec.audio = obs.audio
            if on_step is not None:
                on_step(rec)
            step += 1

    for i, spec in enumerate(sim.specs):
        strategy = strategies[i] if strategies is not None else expected_strategy(env.task, spec)
        if i > 0:
            execute(return_home(expert), -1, i, 0.0)
        first = step
        execute(_chain(expert_plan(expert, env.task, i, strategy), expert, env.task_spec.idle_steps),
                len(segments), i, action_noise_rad)
        segments.append(Segment(len(segments), i, strategy, first, step - first))
    return segments


def _chain(actions: Iterator[np.ndarray], expert: Expert, idle: int) -> Iterator[np.ndarray]:
    yield from actions
    yield from expert.idle(idle)
