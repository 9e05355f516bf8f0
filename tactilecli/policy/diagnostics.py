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

__all__ = ["position_follow"]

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
    from tactilecli.scenes.kinematics import tcp_features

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
                ends.append(float(tcp_features(chunk[-1:, :7])[0, a]))
            gains.append(round((ends[1] - ends[0]) / (2 * shift_m), 4))
        out["steps"][str(k)] = {"gains": gains, "mean": round(float(np.mean(gains)), 4) if gains else None}
    return out
