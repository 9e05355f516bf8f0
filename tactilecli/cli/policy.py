"""``train-policy``, ``evaluate-policy``, ``policy-experiment`` and ``diagnose-policy``: the context-aware
ACT policy."""

from __future__ import annotations

from contextlib import ExitStack
from enum import Enum
from pathlib import Path
from typing import Annotated, Any

import typer

from tactilecli.cli._common import LazyBar, choice_enum, cli_command, console, emit_json, progress_bar
from tactilecli.config import parse_sets
from tactilecli.policy.act.configuration import PRESETS, ContextKind
from tactilecli.seeds import SEEDS_HELP, parse_seeds

__all__ = ["register"]


class Check(str, Enum):
    follow = "follow"
    mel = "mel"


class ObjectSplit(str, Enum):
    seen = "seen"
    unseen = "unseen"


#: The policy presets as a choice, so that a wrong one is a usage error listing them.
Preset: Any = choice_enum("Preset", PRESETS)

#: The task scenes (tactilecli.scenes.tasks.TASKS, written out: that module loads the simulator).
TASK_HELP = "Task scene: rearrange | rearrange-coffee | pour | open-box."
_PRESET_WHAT = {"cpu": "minutes on a 2-core CPU", "tiny": "a smoke test: seconds, learns nothing useful",
                "default": "the full-size model", "state": "no cameras: joints, gripper, TCP pose",
                "lerobot-size": "LeRobot's ACT size; benchmarks"}
PRESET_HELP = "Model/training preset: " + ", ".join(
    f"{name} ({_PRESET_WHAT[name]})" if name in _PRESET_WHAT else name for name in PRESETS) + "."


def _episode_line(ep: int, episodes: int, rows: list[dict[str, Any]]) -> str:
    """One evaluate-policy episode on one line: per object, id, expected>executed strategy, result."""
    parts = []
    for r in rows:
        mark = "ok" if r["success"] else ("decision ok" if r["decision_success"] else "fail")
        part = f"{r['object_id']} {r['expected_strategy']}>{r['executed_strategy'] or '-'} {mark}"
        if not r["success"] and r.get("reason"):
            part += f" ({r['reason']})"
        parts.append(part)
    return f"episode {ep + 1}/{episodes}: " + "; ".join(parts)


def _train_overrides(epochs: int | None, batch_size: int | None, vibro: bool | None, bf16: bool,
                     sets: list[str] | None = None) -> dict[str, Any]:
    out = parse_sets(sets or [])
    if epochs is not None:
        out["train.epochs"] = epochs
    if batch_size is not None:
        out["train.batch_size"] = batch_size
    if bf16:
        out["train.bf16"] = True
    if vibro is not None:  # None: the preset's choice (on for the vision presets, off for state)
        out.setdefault("model.use_vibro", vibro)
    return out


@cli_command
def train_policy_cmd(
    dataset: Annotated[Path, typer.Argument(help="Demonstration dataset (tactilecli ingest-demos).")],
    context: Annotated[ContextKind, typer.Option("--context", help="Object context the policy is conditioned on.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Run folder to create (or resume).")],
    rep: Annotated[Path | None, typer.Option("--rep", help="Representation run (train-rep) that gives the context.")] = None,
    preset: Annotated[Preset, typer.Option("--preset", help=PRESET_HELP)] = Preset.cpu,
    epochs: Annotated[int | None, typer.Option("--epochs", min=1, help="Override the preset's epochs.")] = None,
    batch_size: Annotated[int | None, typer.Option("--batch-size", min=1, help="Override the batch size (32).")] = None,
    vibro: Annotated[bool | None, typer.Option("--vibro/--no-vibro", help="Use the online vibrotactile token (vision + tactile; default: the preset's, off for --obs state).")] = None,
    obs: Annotated[str | None, typer.Option("--obs", help="Observation: vision (both cameras, the paper's) or state (joints, gripper width, TCP pose; no cameras; the state preset).")] = None,
    bf16: Annotated[bool, typer.Option("--bf16", help="Autocast the forward pass to bfloat16.")] = False,
    sets: Annotated[list[str] | None, typer.Option("--set", metavar="SECTION.FIELD=VALUE", help="Override a field: model.dim=64, train.lr=1e-3 (repeatable; the value is read as JSON, else as text, then as the field's type).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue from RUN/checkpoints/last.*.")] = False,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the validation split, initialisation and augmentation.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the metrics as JSON on stdout.")] = False,
) -> None:
    """Train the context-aware ACT policy on demonstrations."""
    from tactilecli.policy import train_policy

    preset = preset.value
    with ExitStack() as stack:  # the bar opens at the first step, with the run's total steps
        metrics = train_policy(dataset, out, context=context, rep=rep, preset=preset, seed=seed, obs=obs,
                               overrides=_train_overrides(epochs, batch_size, vibro, bf16, sets), resume=resume,
                               on_progress=LazyBar(stack, "train-policy", disable=json_out))
    last = metrics["epochs"][-1] if metrics["epochs"] else {}
    # the bar's last status is the same epoch-mean loss
    console.print(f"policy run {out}: {len(metrics['epochs'])} epochs, loss {last.get('loss', float('nan')):.4f} "
                  f"(epoch mean), val L1 "
                  f"{last.get('val_l1') if last.get('val_l1') is not None else float('nan'):.4f}", soft_wrap=True)
    if last.get("val_joint_rad_exec") is not None:
        console.print(f"validation, executed part: joints {last['val_joint_rad_exec']:.3f} rad, gripper "
                      f"{last['val_gripper_mm_exec']:.1f} mm", soft_wrap=True)
    if json_out:
        emit_json(metrics)


@cli_command
def evaluate_policy_cmd(
    run: Annotated[Path, typer.Argument(help="Policy run (train-policy --out).")],
    task: Annotated[str, typer.Argument(help=TASK_HELP)],
    episodes: Annotated[int, typer.Option("--episodes", min=1, help="Rollout episodes.")] = 30,
    objects: Annotated[ObjectSplit, typer.Option("--objects", help="Objects seen in the demos, or unseen ones.")] = ObjectSplit.seen,
    rep: Annotated[Path | None, typer.Option("--rep", help="Representation run (default: the one the policy trained with).")] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the episodes' object draws and placements.")] = 0,
    temporal_ensemble: Annotated[float | None, typer.Option("--temporal-ensemble", min=0.0, help="ACT temporal ensembling coefficient m (query every step).")] = None,
    obs: Annotated[str | None, typer.Option("--obs", help="Check that the run observes vision or state.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the evaluation as JSON on stdout.")] = False,
) -> None:
    """Closed-loop rollouts of a policy in a task scene: decision and overall success."""
    from tactilecli.policy import evaluate_policy

    with ExitStack() as stack:  # the bar opens after validation, with in-episode progress
        bar = LazyBar(stack, "evaluate-policy", disable=json_out)

        def on_episode(ep: int, rows: list[dict[str, Any]]) -> None:  # printed above the live bar
            console.print(_episode_line(ep, episodes, rows), markup=False, highlight=False, soft_wrap=True)

        doc = evaluate_policy(run, task, episodes=episodes, objects=objects.value, seed=seed, rep=rep, obs=obs,
                              temporal_ensemble_coeff=temporal_ensemble, on_progress=bar, on_episode=on_episode)
    d, o = doc["decision"], doc["overall"]
    from tactilecli.policy.rollout import format_count

    head = f"{task}, {objects.value} objects, context {doc['context']}"  # two lines that fit 80 columns
    console.print(f"{head}: decision {format_count(d)}", soft_wrap=True)
    console.print(f"{head}: overall {format_count(o)}", soft_wrap=True)
    console.print(f"wrote {run / 'rollouts' / (task + '-' + objects.value + '.json')}", soft_wrap=True)
    if json_out:
        emit_json(doc)


@cli_command
def policy_experiment_cmd(
    task: Annotated[str, typer.Argument(help=TASK_HELP)],
    dataset: Annotated[Path, typer.Argument(help="Demonstration dataset (tactilecli ingest-demos).")],
    seeds: Annotated[str, typer.Option("--seeds", help=SEEDS_HELP)],
    out: Annotated[Path, typer.Option("--out", "-o", help="Experiment folder (experiment.json, table.md, runs/).")],
    rep: Annotated[Path | None, typer.Option("--rep", help="Representation run for tactile/text contexts.")] = None,
    ce_rep: Annotated[Path | None, typer.Option("--ce-rep", help="CE-baseline run: adds the one-hot configuration.")] = None,
    preset: Annotated[Preset, typer.Option("--preset", help=PRESET_HELP)] = Preset.cpu,
    episodes: Annotated[int, typer.Option("--episodes", min=1, help="Evaluation episodes per run and object set.")] = 30,
    epochs: Annotated[int | None, typer.Option("--epochs", min=1, help="Override the preset's epochs.")] = None,
    variants: Annotated[str | None, typer.Option("--variants", help="Comma-separated subset of the configurations.")] = None,
    obs: Annotated[str | None, typer.Option("--obs", help="Observation of every run: vision or state (the state preset).")] = None,
    sets: Annotated[list[str] | None, typer.Option("--set", metavar="SECTION.FIELD=VALUE", help="Override a field for every run, as train-policy --set (repeatable).")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the experiment as JSON on stdout.")] = False,
) -> None:
    """Train and evaluate the paper's six policy configurations over seeds."""
    from tactilecli.policy import run_policy_experiment

    seed_list = parse_seeds(seeds)
    overrides = parse_sets(sets or [])
    if epochs:
        overrides["train.epochs"] = epochs
    names = [v.strip() for v in variants.split(",") if v.strip()] if variants else None
    with progress_bar("policy-experiment", None, disable=json_out) as advance:
        doc = run_policy_experiment(task, dataset, out, seeds=seed_list, rep=rep, ce_rep=ce_rep, preset=preset.value,
                                    episodes=episodes, overrides=overrides or None, variants=names, obs=obs,
                                    on_progress=lambda done, total, status: advance(1, status=status))
    console.print((out / "table.md").read_text().rstrip())
    console.print(f"experiment {out}: {len(doc['variants'])} configurations x {len(seed_list)} seeds -> {out / 'table.md'}")
    if json_out:
        emit_json(doc)


def _lags(text: str) -> list[int]:
    try:
        lags = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        lags = []
    if not lags or min(lags) < 1:
        from tactilecli.errors import ConfigError

        raise ConfigError(f"--lags {text!r}: expected comma-separated step counts >= 1, e.g. 1,3,8,15")
    return lags


@cli_command
def diagnose_policy_cmd(
    run: Annotated[Path, typer.Argument(help="Policy run (train-policy --out).")],
    dataset: Annotated[Path, typer.Argument(help="Demonstration dataset the run trained on (tactilecli ingest-demos).")],
    check: Annotated[Check, typer.Option("--check", help="follow: does a state policy follow a moved object; mel: how a token policy leans on its log-mel window and its timing.")],
    axis: Annotated[str, typer.Option("--axis", help="follow: the axis the object moves along (x, y or z).")] = "y",
    shift_m: Annotated[float, typer.Option("--shift-m", help="follow: how far the object moves each way (m).")] = 0.08,
    segments: Annotated[int, typer.Option("--segments", min=1, help="follow: demonstration segments measured.")] = 8,
    lags: Annotated[str, typer.Option("--lags", help="mel: window lags in steps, comma-separated.")] = "1,3,8,15",
    rows: Annotated[int, typer.Option("--rows", min=1, help="mel: validation steps measured.")] = 1024,
    json_out: Annotated[bool, typer.Option("--json", help="Print the measurement as JSON on stdout.")] = False,
) -> None:
    """Open-loop checks of a trained policy on its demonstrations (seconds to minutes, no rollout)."""
    from tactilecli.policy.diagnostics import mel_reliance, position_follow

    if check is Check.follow:
        doc = position_follow(run, dataset, shift_m=shift_m, axis=axis, segments=segments)
        console.print(f"{run}: follow of the object moved +-{shift_m} m along {axis} "
                      f"(1 re-aims at it, 0 ignores it), {len(doc['segments'])} segments", soft_wrap=True)
        for k, v in doc["steps"].items():
            mean = "-" if v["mean"] is None else f"{v['mean']:.3f}"
            console.print(f"  step {k:>4}: mean {mean} over {len(v['gains'])} segments", soft_wrap=True)
    else:
        doc = mel_reliance(run, dataset, lags=_lags(lags), rows=rows)
        console.print(f"{run}: open-loop error of the {doc['executed_steps']} executed steps, "
                      f"{doc['rows']} validation steps, per log-mel window heard", soft_wrap=True)
        for mode, e in doc["errors"].items():
            console.print(f"  {mode:<12} joints {e['joint_rad']:.4f} rad  gripper {e['gripper_mm']:.2f} mm",
                          soft_wrap=True)
    if json_out:
        emit_json(doc)


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    app.command("train-policy")(train_policy_cmd)
    app.command("evaluate-policy")(evaluate_policy_cmd)
    app.command("policy-experiment")(policy_experiment_cmd)
    app.command("diagnose-policy")(diagnose_policy_cmd)
