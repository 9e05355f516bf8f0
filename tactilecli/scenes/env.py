"""The task environment for closed-loop rollouts (docs/architecture.md, "Task environment").

``env = make_env("rearrange", objects="seen", seed=0)``; ``obs = env.reset()``; then
``obs = env.step(action)`` at 15 Hz with ``action`` (8,) = 7 joint targets [rad] + gripper
width [m]; ``env.result()`` judges the episode from the simulation state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tactilecli.errors import ConfigError
from tactilecli.scenes._spec import SceneObjectSpec
from tactilecli.scenes.audio import MEL_FRAMES, SceneMicrophones, mel_of_window
from tactilecli.scenes.sim import CONTROL_HZ, SceneSim
from tactilecli.scenes.tasks import EpisodeResult, check_episode, sample_objects, task_spec

__all__ = ["Observation", "SceneObject", "TaskEnv", "make_env"]


@dataclass(frozen=True)
class SceneObject:
    """One object of the scene: its id, current body-centre position (3,) [m], its spec."""

    object_id: str
    xyz: np.ndarray
    spec: SceneObjectSpec


@dataclass
class Observation:
    """What a policy sees at one 15 Hz step.

    qpos: float32 (8,) joints [rad] + gripper width [m]; ext, wrist: uint8 (H, W, 3) (zeros
    when rendering is off); mel: float32 (n_mics, 64, 139) log-mel of the last 1 s of the
    fingertip microphones (None when audio is off); objects: the scene's objects.
    """

    qpos: np.ndarray
    ext: np.ndarray
    wrist: np.ndarray
    mel: np.ndarray | None
    objects: list[SceneObject]
    step: int = 0
    t_s: float = 0.0
    audio: np.ndarray | None = field(default=None, repr=False)  # int16 (2940, n_mics): this step's samples


class TaskEnv:
    """One task scene; ``reset()`` draws a new episode (objects, placements) from the env's RNG."""

    def __init__(self, task: str, *, objects: str = "seen", seed: int = 0, image_size: tuple[int, int] = (96, 96),
                 n_mics: int = 2, render: bool = True, audio: bool = True, mel: bool = True,
                 max_steps: int | None = None, strip_every: int = 15) -> None:
        self.task_spec = task_spec(task)
        self.task = task
        self.objects_set = objects
        if len(image_size) != 2 or min(image_size) < 16:
            raise ConfigError(f"image_size {image_size}: expected (H, W) with both >= 16")
        if not 1 <= n_mics <= 8:
            raise ConfigError(f"n_mics {n_mics}: expected 1..8 fingertip microphones")
        self.seed = int(seed)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.n_mics = n_mics
        self.render_images = render
        self.audio_on = audio
        self.mel_on = mel and audio
        self.max_steps = max_steps if max_steps is not None else {"rearrange": 1500, "rearrange-coffee": 1500,
                                                                  "pour": 900, "open-box": 600}[task]
        self.strip_every = strip_every
        self._rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0x5CE7E]))
        self.episode = -1
        self.sim: SceneSim | None = None
        self.mics: SceneMicrophones | None = None
        self.initial: list[np.ndarray] = []
        self.placements: list[tuple[SceneObjectSpec, np.ndarray, float]] = []
        self.steps = 0
        self._strip: list[np.ndarray] = []

    # ------------------------------------------------------------------ episode

    def reset(self, placements: list[tuple[SceneObjectSpec, np.ndarray, float]] | None = None) -> Observation:
        """Start a new episode (random objects and placements, or the given ``placements``)."""
        self.close()
        self.episode += 1
        self.placements = placements if placements is not None else sample_objects(self.task, self.objects_set, self._rng)
        self.sim = SceneSim(self.placements, image_size=self.image_size, furniture=self.task_spec.furniture)
        self.initial = [p[1].copy() for p in self.placements]
        self.mics = (SceneMicrophones([p[0] for p in self.placements], self.initial, n_mics=self.n_mics,
                                      seed=self.seed * 1000 + self.episode) if self.audio_on else None)
        # Let objects settle on the table before the first observation (not part of the episode).
        for _ in range(3):
            self.sim.step(self.sim.target)
        self.sim.t_s = 0.0
        self.steps = 0
        self._strip = []
        return self._observe(None)

    def _require(self) -> SceneSim:
        if self.sim is None:
            raise ConfigError("TaskEnv: call reset() before step()/result()")
        return self.sim

    def step(self, action: np.ndarray) -> Observation:
        """Apply one 15 Hz action (8,): 7 joint targets [rad] + gripper width [m]."""
        sim = self._require()
        if self.steps >= self.max_steps:
            raise ConfigError(f"TaskEnv {self.task}: episode is over (max_steps {self.max_steps}); call reset()")
        t0 = sim.t_s
        events = sim.step(action)
        self.steps += 1
        chunk = None
        if self.mics is not None:
            speed = float(np.linalg.norm(sim.data.site_xvelp[sim.tcp])) if hasattr(sim.data, "site_xvelp") else \
                float(np.linalg.norm(sim.qvel()) * 0.3)
            chunk = self.mics.step(events, t0, speed, sim.grasp.index)
        return self._observe(chunk)

    def return_home(self) -> Observation:
        """Run the scripted move back to ``HOME_Q`` that the demonstrations make between two
        objects' segments (:func:`tactilecli.scenes.episode.return_home`); the last observation."""
        from tactilecli.scenes.episode import return_home
        from tactilecli.scenes.expert import Expert

        obs = None
        for action in return_home(Expert(self._require())):
            if self.done:
                break
            obs = self.step(action)
        return obs if obs is not None else self._observe(None)

    @property
    def done(self) -> bool:
        return self.steps >= self.max_steps

    def _observe(self, chunk: np.ndarray | None) -> Observation:
        sim = self._require()
        h, w = self.image_size
        if self.render_images:
            ext, wrist = sim.render("ext"), sim.render("wrist")
            if self.steps % self.strip_every == 0:
                self._strip.append(ext)
        else:
            ext = wrist = np.zeros((h, w, 3), np.uint8)
        mel = None
        if self.mel_on and self.mics is not None:
            mel = mel_of_window(self.mics.window())
            assert mel.shape[-1] == MEL_FRAMES
        objs = [SceneObject(s.object_id, sim.object_pose(i)[0], s) for i, s in enumerate(sim.specs)]
        return Observation(sim.qpos().astype(np.float32), ext, wrist, mel, objs, self.steps, self.steps / CONTROL_HZ,
                           chunk)

    def result(self) -> EpisodeResult:
        """Decision and overall success, per object with the reason."""
        return check_episode(self.task, self._require(), self.initial)

    def render_strip(self) -> np.ndarray:
        """uint8 (H, W * k, 3): the external camera once a second of the episode, side by side."""
        if not self._strip:
            h, w = self.image_size
            return np.zeros((h, w, 3), np.uint8)
        return np.concatenate(self._strip, axis=1)

    def exploration(self, i: int, *, out: Path, eps: list[str] | None = None, seed: int = 0) -> Path:
        """A fresh exploration recording of object ``i`` through the synthetic world's capture, at ``out``."""
        from tactilecli.scenes.explore import explore_object

        sim = self._require()
        if not 0 <= i < len(sim.specs):
            raise ConfigError(f"object index {i}: the scene holds {len(sim.specs)} objects (0..{len(sim.specs) - 1})")
        return explore_object(sim.specs[i], eps=eps, seed=seed, out=out)

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None


def make_env(task: str, *, objects: str = "seen", seed: int = 0, image_size: tuple[int, int] = (96, 96),
             n_mics: int = 2, render: bool = True, audio: bool = True, mel: bool = True,
             max_steps: int | None = None) -> TaskEnv:
    """A :class:`TaskEnv` for ``task`` (``rearrange``, ``rearrange-coffee``, ``pour``, ``open-box``)."""
    return TaskEnv(task, objects=objects, seed=seed, image_size=image_size, n_mics=n_mics, render=render,
                   audio=audio, mel=mel, max_steps=max_steps)
