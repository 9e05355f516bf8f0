"""Closed-loop evaluation of a trained policy in a task scene (paper section 4.4, Appendix E).

``evaluate_policy(run, task, *, episodes, objects, seed)``: one scene
(``tactilecli.scenes.make_env`` at the policy's image size and microphone count), reset
for each episode (the scene draws objects and placements from its seeded RNG); for each object in turn the object context is inferred
from a fresh exploration of that object using only the EPs the token learner favours (never the
label, except for ``oracle``), then the policy runs on that object until it outputs an idle chunk
(or a step cap of 1.5x the longest demonstrated segment) and moves to the next object. The
scene's ``result()`` judges each object: decision (expected vs executed strategy) and overall
success. Counts are per object trial, as in the paper's table ``policy-results-all``.

Writes ``RUN/rollouts/<task>-<objects>.json`` (layout in docs/architecture.md, "Policy
evaluation") and a frame strip ``RUN/rollouts/<task>-<objects>/episode<k>.png`` for the first
``strips`` episodes.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.errors import ConfigError, ModelError
from tactilecli.jsonio import atomic_path, write_json
from tactilecli.labels import AXES
from tactilecli.policy.act.configuration import ContextKind
from tactilecli.policy.checkpoint import load_anchors, load_policy
from tactilecli.policy.context import make_provider
from tactilecli.policy.runtime import PolicyRunner
from tactilecli.progress import ProgressFn

__all__ = ["count_block", "evaluate_policy", "format_count", "summarise", "wilson_interval"]

#: Called after each episode with its index and its per-object trial rows (as in ``trials``).
EpisodeFn = Callable[[int, list[dict[str, Any]]], None]
#: In-episode progress is reported every this many control steps.
PROGRESS_EVERY_STEPS = 15
EnvFactory = Callable[..., Any]


def _labels_of(spec: Any) -> dict[str, str]:
    if isinstance(spec, dict):
        return {axis: str(spec.get(axis)) for axis in AXES}
    return {axis: str(getattr(spec, axis, None)) for axis in AXES}


def wilson_interval(success: int, total: int, z: float = 1.959964) -> tuple[float, float] | None:
    """Wilson score interval (95 % by default) of ``success`` out of ``total``; None for no trials."""
    if total <= 0:
        return None
    p = success / total
    denom = 1.0 + z * z / total
    centre = (p + z * z / (2 * total)) / denom
    half = z * np.sqrt(p * (1 - p) / total + z * z / (4 * total * total)) / denom
    return max(0.0, float(centre - half)), min(1.0, float(centre + half))


def count_block(success: int, total: int) -> dict[str, Any]:
    """``{success, total, rate, ci95: [lo, hi]}`` (Wilson 95 %)."""
    ci = wilson_interval(success, total)
    return {"success": success, "total": total, "rate": round(success / total, 4) if total else None,
            "ci95": [round(ci[0], 4), round(ci[1], 4)] if ci is not None else None}


def format_count(block: dict[str, Any]) -> str:
    """``12/30 (0.40, 95% CI 0.25-0.58)``."""
    if not block.get("total"):
        return "0/0"
    ci = block.get("ci95") or wilson_interval(block["success"], block["total"])
    assert ci is not None  # total > 0
    return f"{block['success']}/{block['total']} ({block['rate']:.2f}, 95% CI {ci[0]:.2f}-{ci[1]:.2f})"


_count = count_block


def summarise(trials: list[dict[str, Any]]) -> dict[str, Any]:
    """Decision and overall counts/rates over object trials, overall and per expected strategy."""
    def block(rows: list[dict[str, Any]]) -> dict[str, Any]:
        return {"decision": _count(sum(r["decision_success"] for r in rows), len(rows)),
                "overall": _count(sum(r["success"] for r in rows), len(rows))}

    doc = block(trials)
    strategies = sorted({r["expected_strategy"] for r in trials})
    doc["per_strategy"] = {s: block([r for r in trials if r["expected_strategy"] == s]) for s in strategies}
    return doc


def _save_strip(frames: np.ndarray, path: Path) -> None:
    from PIL import Image

    arr = np.asarray(frames)
    if arr.ndim == 4:  # (k, H, W, 3) -> one row
        arr = np.concatenate(list(arr), axis=1)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ModelError(f"render_strip returned shape {arr.shape}: expected (H, W, 3) or (k, H, W, 3)")
    with atomic_path(path) as tmp:
        Image.fromarray(arr.astype(np.uint8)).save(tmp, format="PNG")


def _default_env_factory() -> EnvFactory:
    from tactilecli.scenes.env import make_env

    return make_env


def evaluate_policy(
    run: str | Path,
    task: str,
    *,
    episodes: int = 30,
    objects: str,
    seed: int = 0,
    rep: str | Path | None = None,
    strips: int | None = None,
    idle_tolerance: float = 0.03,
    max_steps_per_object: int | None = None,
    temporal_ensemble_coeff: float | None = None,
    env_factory: EnvFactory | None = None,
    on_progress: ProgressFn | None = None,
    on_episode: EpisodeFn | None = None,
    obs: str | None = None,
) -> dict[str, Any]:
    """Roll the policy in ``run`` out in ``task``; returns (and writes) the evaluation document.

    ``on_progress(done, episodes, status)``: ``done`` counts episodes, fractional inside one (every
    :data:`PROGRESS_EVERY_STEPS` steps). ``on_episode(index, rows)`` after each episode.
    ``obs`` (optional): the observation kind the run must have (``vision`` or ``state``).
    """
    if episodes <= 0:
        raise ConfigError(f"--episodes {episodes}: expected a positive number")
    if objects not in ("seen", "unseen"):
        raise ConfigError(f"--objects {objects!r}: expected seen or unseen")
    policy = load_policy(run)
    root = Path(run)
    if obs is not None and obs != policy.config.model.obs:
        raise ConfigError(f"--obs {obs}: the policy in {root} observes {policy.config.model.obs!r}")
    tasks = policy.doc.get("tasks") or []
    if tasks and task not in tasks:
        raise ConfigError(f"TASK {task!r}: the policy in {root} was trained on {', '.join(tasks)}")
    kind = policy.config.context
    rep_path = rep if rep is not None else policy.doc.get("rep")
    if kind not in (ContextKind.none, ContextKind.oracle) and rep_path is None:
        raise ModelError(f"{root}: context {kind.value} needs the representation run: pass --rep RUN")
    if rep_path is not None and not Path(rep_path).is_dir():
        raise ModelError(f"--rep {rep_path}: not a folder: expected the representation run the policy was trained with")
    provider = make_provider(kind, rep_path if kind is not ContextKind.oracle else None, anchors=load_anchors(root))
    eps = provider.rep.favoured_eps() if provider.rep is not None else None
    cap = max_steps_per_object or int(1.5 * int(policy.doc.get("max_segment_steps", 300)))
    runner = PolicyRunner(policy, idle_tolerance=idle_tolerance, temporal_ensemble_coeff=temporal_ensemble_coeff)
    factory = env_factory or _default_env_factory()
    out_dir = root / "rollouts"
    stem = f"{task}-{objects}"
    trials: list[dict[str, Any]] = []
    strip_paths: list[str] = []
    t0 = time.perf_counter()
    h, w = policy.config.model.image_size
    state_obs = policy.config.model.obs == "state"
    if strips is None:
        strips = 1 if state_obs else 3
    extra: dict[str, Any] = {} if policy.config.model.use_vibro else {"audio": False}  # no microphones to simulate
    if state_obs and strips == 0:
        extra["render"] = False  # nothing looks at the cameras
    env = factory(task, objects=objects, seed=seed, image_size=(h, w), n_mics=policy.config.model.n_mics, **extra)
    scratch = Path(tempfile.mkdtemp(prefix="tactilecli-explore-"))  # one object's exploration at a time
    try:
        for ep in range(episodes):
            if state_obs and hasattr(env, "render_images"):
                env.render_images = ep < strips  # cameras only for the frame strips
            observation = env.reset()
            inferred: list[dict[str, Any]] = []
            steps_used: list[int] = []
            n_objects = max(len(observation.objects), 1)
            for i, obj in enumerate(list(observation.objects)):
                if i > 0 and not getattr(env, "done", False):
                    observation = env.return_home()  # the demos' scripted move between segments
                truth = _labels_of(obj.spec)
                exploration = None
                if kind not in (ContextKind.none, ContextKind.oracle):
                    exploration = env.exploration(i, eps=eps, seed=seed * 10_007 + ep,
                                                  out=scratch / f"explore-e{ep}-o{i}.mcap")
                ctx, info = provider.rollout(exploration, truth, eps=eps)
                if exploration is not None:
                    Path(exploration).unlink(missing_ok=True)  # 38 MB each; the context is kept
                inferred.append(info)
                runner.reset(ctx, np.asarray(observation.objects[i].xyz, np.float32))
                n = 0
                while n < cap and not getattr(env, "done", False):
                    action = runner.act(observation)
                    if runner.idle:
                        break
                    observation = env.step(action)
                    n += 1
                    if on_progress is not None and n % PROGRESS_EVERY_STEPS == 0:
                        on_progress(ep + min((i + n / cap) / n_objects, 0.99), episodes,
                                    f"episode {ep + 1}/{episodes} object {i + 1}/{n_objects} step {n}")
                steps_used.append(n)
            result = env.result()
            first_row = len(trials)
            for j, row in enumerate(result.per_object):
                decision = row.get("decision")
                if decision is None:
                    decision = row["expected_strategy"] == row["executed_strategy"]
                trials.append({
                    "episode": ep, "object_id": row["object_id"],
                    "expected_strategy": row["expected_strategy"], "executed_strategy": row["executed_strategy"],
                    "held_strategy": row.get("held_strategy"),
                    "decision_success": bool(decision), "success": bool(row["success"]), "reason": row.get("reason"),
                    "close": row.get("close"),
                    "steps": steps_used[j] if j < len(steps_used) else None,
                    "inferred": inferred[j].get("pred") if j < len(inferred) else None,
                })
            if ep < strips:
                path = out_dir / stem / f"episode{ep}.png"
                _save_strip(env.render_strip(), path)
                strip_paths.append(str(path.relative_to(root)))
            if on_episode is not None:
                on_episode(ep, trials[first_row:])
            if on_progress is not None:
                on_progress(ep + 1, episodes, f"episode {ep + 1}/{episodes}")
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
        close = getattr(env, "close", None)
        if callable(close):
            close()
    times = runner.chunk_times_ms
    doc: dict[str, Any] = {
        "kind": "policy-evaluation", "task": task, "objects": objects, "context": kind.value,
        "vibro": policy.config.model.use_vibro, "episodes": episodes, "seed": seed,
        **summarise(trials),
        "eps": eps, "trials": trials, "strips": strip_paths,
        "chunk_ms": {"mean": float(np.mean(times)) if times else None,
                     "p95": float(np.percentile(times, 95)) if times else None, "n": len(times)},
        **({"ik_ms": {"mean": float(np.mean(runner.ik_times_ms)), "p95": float(np.percentile(runner.ik_times_ms, 95)),
                      "n": len(runner.ik_times_ms)},
            "ik_error_mm": {"p95": float(np.percentile(runner.ik_errors_m, 95) * 1000),
                            "max": float(np.max(runner.ik_errors_m) * 1000)}} if runner.ik_times_ms else {}),
        "time_s": round(time.perf_counter() - t0, 3),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / f"{stem}.json", doc)
    return doc
