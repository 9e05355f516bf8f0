"""Open-loop checks of a trained policy that cost seconds, before any rollout.

``position_follow(run, dataset)``: does the policy follow the object's position, or the arm's
state? For each of the first ``segments`` demonstration segments and each step offset, it holds
the arm's state of that demo step and the object's context fixed, moves the object position by
-``shift_m`` and +``shift_m`` along one axis, predicts one chunk for each and measures how far
the TCP of the chunk's last target (forward kinematics) moves along that axis, as a fraction of
the ``2 * shift_m`` it should move if the policy re-aimed at the moved object. 1 follows the
object; 0 ignores it. In demonstrations that all start in one posture, the arm's state on the way
already says where the object is, and a policy trained with little proprioception noise follows
less and less of the object the further along it is (docs/policy.md, "Proprioception noise").

``mel_reliance(run, dataset)``: how much does a policy with the vibrotactile token lean on the
log-mel window, and on its timing? On validation steps it measures the open-loop error of the
executed part of the chunk (joint rad, gripper mm) with the step's own window, with the window of
``lag`` steps earlier in the same segment, with the window of a random other validation step and
with the training mean (silence after standardising). A policy that uses the window as a clock of
the demonstration's own timing loses its accuracy at lags of a few steps; in a rollout its own
timing differs from the demonstrator's by that much (docs/policy.md, "The vibrotactile token").

The context is the training context of the segment's true properties (no exploration run).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from tactilecli.errors import ConfigError
from tactilecli.policy.act.keys import ACTION
from tactilecli.policy.checkpoint import load_anchors, load_policy
from tactilecli.policy.context import make_provider
from tactilecli.policy.data import open_demos
from tactilecli.policy.runtime import PolicyRunner

__all__ = ["mel_reliance", "position_follow"]

_AXES = {"x": 0, "y": 1, "z": 2}


def position_follow(run: str | Path, dataset: str | Path, *, shift_m: float = 0.08, axis: str = "y",
                    steps: Sequence[int] = (0, 10, 20), segments: int = 8) -> dict[str, Any]:
    """Follow gain per step offset: ``{"shift_m", "axis", "segments": [ids], "steps": {"k":
    {"gains": [per segment], "mean": float}}}``; a segment shorter than an offset is skipped there."""
    if axis not in _AXES:
        raise ConfigError(f"axis {axis!r}: expected one of x, y, z")
    if not shift_m > 0:
        raise ConfigError(f"shift_m={shift_m}: expected a positive distance in metres")
    if segments < 1 or any(int(k) < 0 for k in steps):
        raise ConfigError(f"segments={segments}, steps={list(steps)}: expected at least one segment and offsets >= 0")
    policy = load_policy(run)
    cfg = policy.config
    if cfg.model.obs != "state":
        raise ConfigError(f"{run}: a {cfg.model.obs!r} policy: the follow check holds a demo step's state, which needs model.obs 'state'")
    if not cfg.model.use_position:
        raise ConfigError(f"{run}: context {cfg.context.value!r} gives the policy no object position to follow")
    provider = make_provider(cfg.context, policy.doc.get("rep"), anchors=load_anchors(Path(run)))
    runner = PolicyRunner(policy)
    demos = open_demos(dataset)
    seg = demos.segments
    qpos = demos.qpos
    xyz = demos.object_xyz()
    a = _AXES[axis]
    rng = np.random.default_rng(0)
    chosen = list(range(min(segments, len(seg))))
    out: dict[str, Any] = {"shift_m": shift_m, "axis": axis,
                           "segments": [str(seg["segment_id"].iloc[i]) for i in chosen], "steps": {}}
    for k in steps:
        gains = []
        for i in chosen:
            if int(k) >= int(seg["n_steps"].iloc[i]):
                continue
            context = provider.training(demos.labels(i), rng)
            obs = SimpleNamespace(qpos=np.asarray(qpos[int(seg["first_step"].iloc[i]) + int(k)], np.float32), mel=None)
            ends = []
            for sign in (-1.0, 1.0):
                p = np.asarray(xyz[i], np.float32).copy()
                p[a] += sign * shift_m
                runner.reset(context, p)
                chunk = runner.norm.unscale(ACTION, runner.predict_chunk(obs))
                ends.append(float(runner.tcp_targets(chunk[-1:])[0, a]))
            gains.append(round((ends[1] - ends[0]) / (2 * shift_m), 4))
        out["steps"][str(k)] = {"gains": gains, "mean": round(float(np.mean(gains)), 4) if gains else None}
    return out


def mel_reliance(run: str | Path, dataset: str | Path, *, lags: Sequence[int] = (1, 3, 8, 15), rows: int = 1024,
                 seed: int = 0) -> dict[str, Any]:
    """Open-loop error per window: ``{"rows", "executed_steps", "errors": {"own" | "lag_K" |
    "other_step" | "mean_window": {"joint_rad", "gripper_mm"}}}`` over up to ``rows`` validation
    steps (every segment's steps when the run has no validation split), drawn with ``seed``."""
    import torch

    from tactilecli.policy.act.keys import ACTION_IS_PAD, MEL, SEGMENT
    from tactilecli.policy.act.processing import make_batch
    from tactilecli.policy.data import DemoSampler, action_layout, split_segments

    if rows < 1 or any(int(k) < 1 for k in lags):
        raise ConfigError(f"rows={rows}, lags={list(lags)}: expected at least one row and lags >= 1 step")
    policy = load_policy(run)
    cfg = policy.config
    if not cfg.model.use_vibro:
        raise ConfigError(f"{run}: the policy has no vibrotactile token (model.use_vibro false): no window to vary")
    provider = make_provider(cfg.context, policy.doc.get("rep"), anchors=load_anchors(Path(run)))
    demos = open_demos(dataset)
    vision = cfg.model.obs == "vision"
    if not vision:
        demos.with_tcp()
    train_ids, val_ids = split_segments(demos, cfg.train.val_fraction, cfg.seed,
                                        include_failed=cfg.train.include_failed)
    ids = val_ids if len(val_ids) else np.r_[train_ids, val_ids]
    sampler = DemoSampler(demos, ids, cfg.model.chunk_size, images=vision, mel=True, **action_layout(cfg.model))
    if len(sampler) == 0:
        raise ConfigError(f"{dataset}: no demonstration step to measure")
    rng = np.random.default_rng(seed)
    picked = np.sort(rng.choice(len(sampler), size=min(rows, len(sampler)), replace=False))
    xyz = demos.object_xyz()
    norm = policy.normalizer
    half = norm.half_range(ACTION)
    n_exec = cfg.model.n_action_steps
    model = policy.model.eval()

    def window_of(steps: np.ndarray) -> np.ndarray:  # another step's window: any row's
        order = np.argsort(steps)
        return np.asarray(demos.mel[steps[order]], np.float32)[np.argsort(order)]

    modes = ["own", *(f"lag_{int(k)}" for k in lags), "other_step", "mean_window"]
    sums = {m: np.zeros(half.shape[0]) for m in modes}
    count = 0.0
    for i in range(0, len(picked), 128):
        part = picked[i:i + 128]
        raw = sampler.gather(part)
        own = raw[MEL]
        ctx = np.stack([provider.training(demos.labels(k), rng) for k in raw[SEGMENT]])
        other = window_of(sampler.steps[rng.integers(0, len(sampler), len(part))])
        keep = None
        for m in modes:
            if m.startswith("lag_"):  # the segment's window K steps earlier (at most its first)
                raw[MEL] = sampler.gather(part, mel_lag=np.full(len(part), int(m[4:])))[MEL]
            elif m == "other_step":
                raw[MEL] = other
            elif m == "own":
                raw[MEL] = own
            batch = make_batch(raw, ctx, xyz[raw[SEGMENT]], norm)
            if m == "mean_window":
                batch[MEL] = torch.zeros_like(batch[MEL])
            pred = model.predict_chunk(batch)[:, :n_exec]  # under inference_mode
            keep = (~batch[ACTION_IS_PAD][:, :n_exec]).unsqueeze(-1).double()
            sums[m] += ((pred - batch[ACTION][:, :n_exec]).abs().double() * keep).sum((0, 1)).numpy()
        assert keep is not None
        count += float(keep.sum())
    errors = {}
    for m in modes:
        e = sums[m] / max(count, 1.0) * half
        errors[m] = {"joint_rad": round(float(e[:7].mean()), 5), "gripper_mm": round(float(e[7] * 1000), 4)}
    return {"rows": int(len(picked)), "executed_steps": n_exec, "errors": errors}
