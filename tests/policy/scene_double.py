"""A scene with the documented TaskEnv interface, for testing the rollout loop on its own.

It is not a physics scene (that is tactilecli.scenes): the joints follow the commanded
action exactly, and the current object counts as placed when joints 0 and 1 come within
``radius`` of one of the strategy targets of ``tests/policy/conftest.py``; the strategy of the
nearest target is the one executed. Overall success also needs the gripper width within 5 mm
of the expected one. The cameras show the same coloured patches as the synthetic demos.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.labels import AXIS_CLASSES
from tests.policy.conftest import OBJECTS, STRATEGY, target_for


@dataclass
class SceneObject:
    object_id: str
    xyz: np.ndarray
    spec: dict[str, str]


@dataclass
class Observation:
    qpos: np.ndarray
    ext: np.ndarray
    wrist: np.ndarray
    mel: np.ndarray
    objects: list[SceneObject]


@dataclass
class EpisodeResult:
    decision_success: bool
    overall_success: bool
    per_object: list[dict[str, Any]]


class DoubleEnv:
    def __init__(self, task: str, *, objects: str, seed: int, image_size: tuple[int, int] = (48, 48), n_mics: int = 2,
                 n_objects: int = 3, workdir: Path, radius: float = 0.08, audio: bool = True) -> None:
        if task != "rearrange":
            raise ValueError(task)
        self.rng = np.random.default_rng(seed)
        self.n_objects = n_objects
        self.size = image_size[0]
        self.n_mics = n_mics
        self.audio = audio
        self.closed = False
        self.workdir = workdir
        self.radius = radius
        self.explorations: list[tuple[int, tuple[str, ...] | None]] = []
        self.exploration_paths: list[Path] = []
        self.frames: list[np.ndarray] = []

    def _obs(self) -> Observation:
        img = np.full((self.size, self.size, 3), 40, np.uint8)
        if self.current < len(self.specs):
            spec, k = self.specs[self.current], self.slots[self.current]
            c = AXIS_CLASSES["content"].index(spec["content"])
            img[10:30, 10 + 5 * k:30 + 5 * k, c % 3] = 200
        self.frames.append(img)
        wrist = np.clip(img.astype(np.int16) + 20, 0, 255).astype(np.uint8)
        mel = self.rng.normal(-40, 5, (self.n_mics, 64, 139)).astype(np.float32) if self.audio else None
        objs = [SceneObject(s["object_id"], np.array([0.4 + 0.1 * k, -0.2 + 0.2 * k, 0.05], np.float32), dict(s))
                for s, k in zip(self.specs, self.slots, strict=True)]
        return Observation(self.q.copy(), img, wrist, mel, objs)

    def reset(self) -> Observation:
        order = self.rng.permutation(len(OBJECTS))[: self.n_objects]
        self.specs = [OBJECTS[i] for i in order]
        self.slots = [int(i) for i in order]
        self.frames = []
        self.q = self.rng.normal(0, 0.05, 8).astype(np.float32)
        self.q0 = self.q.copy()
        self.homed = 0
        self.current = 0
        self.placed: list[dict[str, Any]] = []
        return self._obs()

    def step(self, action: np.ndarray) -> Observation:
        action = np.asarray(action, np.float32)
        assert action.shape == (8,)
        self.q = action.copy()
        if self.current < len(self.specs):
            targets = {STRATEGY[o["object_id"]]: target_for(o) for o in OBJECTS}
            dist = {s: float(np.linalg.norm(self.q[:2] - t[:2])) for s, t in targets.items()}
            best = min(dist, key=dist.get)
            if dist[best] < self.radius:
                spec = self.specs[self.current]
                expected = STRATEGY[spec["object_id"]]
                grip_ok = abs(float(self.q[7]) - float(target_for(spec)[7])) < 0.005
                self.placed.append({"object_id": spec["object_id"], "expected_strategy": expected,
                                    "executed_strategy": best, "success": best == expected and grip_ok,
                                    "reason": None if best == expected and grip_ok else ("wrong strategy" if best != expected else "grip")})
                self.current += 1
        return self._obs()

    def return_home(self) -> Observation:
        self.homed += 1
        self.q = self.q0.copy()
        return self._obs()

    def exploration(self, i: int, *, out: Path, eps: list[str] | None = None, seed: int = 0) -> Path:
        self.explorations.append((i, tuple(eps) if eps else None))
        out.write_bytes(b"exploration stand-in")
        self.exploration_paths.append(out)
        return out

    def result(self) -> EpisodeResult:
        rows = list(self.placed)
        for spec in self.specs[len(rows):]:
            rows.append({"object_id": spec["object_id"], "expected_strategy": STRATEGY[spec["object_id"]],
                         "executed_strategy": "none", "success": False, "reason": "never placed"})
        return EpisodeResult(all(r["expected_strategy"] == r["executed_strategy"] for r in rows),
                             all(r["success"] for r in rows), rows)

    def close(self) -> None:
        self.closed = True

    def render_strip(self) -> np.ndarray:
        idx = np.linspace(0, len(self.frames) - 1, 4).astype(int)
        return np.concatenate([self.frames[i] for i in idx], axis=1)
