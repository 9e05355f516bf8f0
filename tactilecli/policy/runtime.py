"""Running a trained policy step by step: chunked execution, temporal ensembling, idle detection.

The policy predicts a chunk of ``chunk_size`` actions (64 vision presets, 32 ``state``);
``n_action_steps`` (32 / 8) of them are executed at 15 Hz before the next query. With
``temporal_ensemble_coeff`` set, the policy is queried every step and the predictions for the
current step from the chunks of the last ``ensemble_window`` steps (16, about 1 s at 15 Hz; ACT's
50 Hz window of a whole chunk would keep 4 s old predictions here) are averaged with ACT's
weights ``w_i = exp(-m * i)`` (i = 0 for the oldest prediction).

Idle: the demonstrations end each object's segment with idle steps (the action repeats the last
target, the home pose). A newly predicted chunk whose executed part holds still (spread below
``idle_tolerance`` in the [-1, 1] scaled units) at the current joint state (within twice that)
is *idle*: the object is done and a multi-object rollout moves to the next object. Short pauses
inside a segment (a few steps while the gripper closes) do not fill the 32 executed steps.

Object-frame actions (``model.tcp_action``): an action row also holds the TCP pose of its joint
targets, the position relative to the object's context position. The runner executes that pose:
IK from the row's own joint targets (seed and null-space target, so the posture family is the
one the policy predicted), the gripper width as predicted. With ``model.tcp_blend`` the position
is the object-frame one near the object and the base-frame one far from it. ``ik_times_ms`` records each solve.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any

import numpy as np
import torch

from tactilecli.policy.act.keys import ACTION, EXT, MEL, QPOS, TCP, WRIST
from tactilecli.policy.act.processing import make_batch
from tactilecli.policy.checkpoint import LoadedPolicy

__all__ = ["PolicyRunner"]


class PolicyRunner:
    """One policy, one object at a time. ``act(obs)`` returns the next (8,) action in rad / m."""

    def __init__(self, policy: LoadedPolicy, *, idle_tolerance: float = 0.03,
                 temporal_ensemble_coeff: float | None = None) -> None:
        self.policy = policy
        self.model = policy.model.eval()
        self.cfg = policy.config.model
        self.norm = policy.normalizer
        self.idle_tolerance = idle_tolerance
        coeff = temporal_ensemble_coeff if temporal_ensemble_coeff is not None else self.cfg.temporal_ensemble_coeff
        self.coeff = coeff
        self.vision = self.cfg.obs == "vision"
        idle = policy.doc.get("idle_action") if isinstance(getattr(policy, "doc", None), dict) else None
        self.idle_action = np.asarray(idle, np.float32) if idle is not None else None
        self.tcp_action = self.cfg.tcp_action
        self.chunk_times_ms: list[float] = []
        self.ik_times_ms: list[float] = []
        self.ik_errors_m: list[float] = []
        self.reset(np.zeros(self.cfg.context_dim, np.float32), np.zeros(3, np.float32))

    def reset(self, context: np.ndarray, xyz: np.ndarray) -> None:
        """Start on a new object: its context vector (context_dim,) and position (3,) in metres."""
        context = np.asarray(context, np.float32).reshape(-1)
        if context.shape[0] != self.cfg.context_dim:
            from tactilecli.errors import ModelError

            raise ModelError(f"object context of width {context.shape[0]}: the policy expects {self.cfg.context_dim}")
        self._context = context[None]
        self._xyz = np.asarray(xyz, np.float32).reshape(1, 3)
        self._queue: deque[np.ndarray] = deque()
        self._history: list[tuple[int, np.ndarray]] = []  # (start step, scaled chunk) for ensembling
        self._t = 0
        self.idle = False

    def _batch(self, obs: Any) -> dict[str, torch.Tensor]:
        mel = obs.mel
        if mel is None:
            if self.cfg.use_vibro:
                from tactilecli.errors import ModelError

                raise ModelError("observation has no log-mel (audio off): this policy uses the vibrotactile token")
            mel = np.zeros((self.cfg.n_mics, self.cfg.mel_bins, self.cfg.mel_frames), np.float32)
        qpos = np.asarray(obs.qpos, np.float32).reshape(1, -1)
        raw = {QPOS: qpos, MEL: np.asarray(mel, np.float32)[None]}
        if self.vision:
            raw[EXT] = np.asarray(obs.ext)[None]
            raw[WRIST] = np.asarray(obs.wrist)[None]
        else:
            from tactilecli.scenes.kinematics import tcp_features

            raw[TCP] = tcp_features(qpos)
        return make_batch(raw, self._context, self._xyz, self.norm)

    def predict_chunk(self, obs: Any) -> np.ndarray:
        """Scaled chunk (chunk_size, 8) for the observation; records the time it took."""
        t0 = time.perf_counter()
        out = self.model.predict_chunk(self._batch(obs))[0].numpy()
        self.chunk_times_ms.append((time.perf_counter() - t0) * 1000.0)
        return out

    def tcp_targets(self, chunk: np.ndarray) -> np.ndarray:
        """(C, 3) TCP positions in the base frame (m) that an unscaled chunk commands: its TCP part
        with ``model.tcp_action`` (plus the object position in the object frame), else the
        forward kinematics of its joint targets."""
        if not self.tcp_action:
            from tactilecli.scenes.kinematics import tcp_features

            return tcp_features(chunk[:, :7])[:, :3]
        origin = self._xyz[0] if self.cfg.use_position else np.zeros(3, np.float32)
        rel = np.asarray(chunk[:, 8:11], np.float32)
        pos = rel + origin
        if self.cfg.tcp_blend:
            # the object frame near the object, the base frame far from it (model.tcp_blend)
            near, far = self.cfg.blend_near_m, self.cfg.blend_far_m
            w = np.clip((far - np.linalg.norm(rel[:, :2], axis=1)) / (far - near), 0.0, 1.0)[:, None]
            pos = w * pos + (1.0 - w) * np.asarray(chunk[:, 17:20], np.float32)
        return pos

    def _execute(self, row: np.ndarray) -> np.ndarray:
        """The (8,) joint + gripper action that carries out one unscaled action row."""
        if not self.tcp_action:
            return row
        from tactilecli.scenes.kinematics import rotation_from_columns, tcp_ik

        t0 = time.perf_counter()
        pos = self.tcp_targets(row[None])[0]
        q, err = tcp_ik(pos, rotation_from_columns(row[11:17]), row[:7])
        self.ik_times_ms.append((time.perf_counter() - t0) * 1000.0)
        self.ik_errors_m.append(err)
        return np.concatenate([q, row[7:8]]).astype(np.float32)

    def _scaled_joints(self, rows: np.ndarray) -> np.ndarray:
        """(N, 8) joint targets + gripper width of action-like rows (N, >= 8), scaled as actions."""
        rows = np.asarray(rows, np.float32)[:, :8]
        width = self.cfg.action_dim
        return self.norm.scale(ACTION, np.pad(rows, ((0, 0), (0, width - 8))))[:, :8]

    def _is_idle(self, chunk: np.ndarray, obs: Any) -> bool:
        """Idle: the first ``idle_window`` steps of the chunk (at least the executed part) hold still
        (spread < tolerance) at the current state (within 2x tolerance, which allows for the
        controller's steady-state tracking error) and, where the run records it, at the pose the
        demonstrated segments end in (within max(0.1, 3x tolerance) scaled: a pause mid-task, e.g.
        while pouring, is not the end)."""
        n = min(self.cfg.chunk_size, max(self.cfg.n_action_steps, self.cfg.idle_window))
        a = self._scaled_joints(chunk[:n])
        q = self._scaled_joints(np.asarray(obs.qpos, np.float32).reshape(1, -1))
        still = float(np.ptp(a, axis=0).max()) < self.idle_tolerance
        if not (still and float(np.abs(a - q).max()) < 2 * self.idle_tolerance):
            return False
        if self.idle_action is None:
            return True
        home = self._scaled_joints(self.idle_action.reshape(1, -1))
        return float(np.abs(a[:, :7] - home[:, :7]).max()) < max(0.1, 3 * self.idle_tolerance)

    def act(self, obs: Any) -> np.ndarray:
        """Next action (8,): 7 joint targets (rad) + gripper width (m). Sets ``idle`` on an idle chunk."""
        if self.coeff is not None:
            scaled = self.predict_chunk(obs)
            self._history.append((self._t, scaled))
            window = min(self.cfg.chunk_size, self.cfg.ensemble_window)
            self._history = [(s, c) for s, c in self._history if self._t - s < window]
            preds = np.stack([c[self._t - s] for s, c in self._history])  # oldest first
            w = np.exp(-self.coeff * np.arange(len(preds)))
            action = self.norm.unscale(ACTION, (preds * (w / w.sum())[:, None]).sum(0)[None])[0]
            if self._is_idle(self.norm.unscale(ACTION, scaled), obs):
                self.idle = True
            self._t += 1
            return self._execute(action)
        if not self._queue:
            chunk = self.norm.unscale(ACTION, self.predict_chunk(obs))
            if self._is_idle(chunk, obs):
                self.idle = True
            self._queue.extend(chunk[: self.cfg.n_action_steps])
        self._t += 1
        return self._execute(self._queue.popleft())
