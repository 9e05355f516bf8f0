"""The paper's seven policy configurations on one task and several seeds (section 4.4).

====================== ================================= =========== =====
name                   label                             context     vibro
====================== ================================= =========== =====
none                   Baseline w/o context              none        yes
no-position            Baseline w/o obj position         no-position yes
tactile-vision         Tactile context, vision only      tactile     no
tactile-vision-tactile Tactile context, vision + tactile tactile     yes
text-vision            Text context, vision only         text        no
text-vision-tactile    Text context, vision + tactile    text        yes
oracle                 Oracle w/ GT text context         oracle      yes
====================== ================================= =========== =====

(``onehot``, the CE-baseline context of table (a), runs too when ``ce_rep`` is given.
``oracle-vision``, the oracle context without the vibrotactile token, is not one of the paper's
rows and runs only when ``variants`` names it: it separates the token's effect from the
context's, since the paper's oracle row carries the token and its text rows do not.)

``run_policy_experiment(task, dataset, out, *, seeds, rep, ...)`` trains each configuration per
seed under ``DIR/runs/<name>/seed<k>/`` (a finished run is reused, an interrupted one resumed),
evaluates it on seen and unseen objects and writes ``DIR/experiment.json`` (with the ``overrides``
every run trained with, ``--set`` included, and the ``settings`` among them that differ from the
preset's) and ``DIR/table.md``
(counts summed over seeds, in the layout of the paper's table ``policy-results-all``) after
every configuration, so that a stopped experiment keeps the rows it finished. Each configuration
that reads a representation run (tactile, text, one-hot) records which one as
``representation``: its folder, preset, seed, head, dataset and the SHA-256 of its weights, so
that two experiments on different runs are told apart (the report labels their rows by it).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.errors import ConfigError
from tactilecli.jsonio import read_json, to_jsonable, write_json
from tactilecli.policy.act.configuration import ContextKind, resolve_obs
from tactilecli.policy.rollout import count_block, evaluate_policy
from tactilecli.policy.train import train_policy
from tactilecli.progress import ProgressFn
from tactilecli.seeds import check_seeds

__all__ = ["ORACLE_VISION", "VARIANTS", "Variant", "non_preset_settings", "representation_of", "run_policy_experiment"]


@dataclass(frozen=True)
class Variant:
    name: str
    label: str
    context: ContextKind
    vibro: bool


VARIANTS: tuple[Variant, ...] = (
    Variant("none", "Baseline w/o context", ContextKind.none, True),
    Variant("no-position", "Baseline w/o obj position", ContextKind.no_position, True),
    Variant("tactile-vision", "Tactile context, vision only", ContextKind.tactile, False),
    Variant("tactile-vision-tactile", "Tactile context, vision + tactile", ContextKind.tactile, True),
    Variant("text-vision", "Text context, vision only", ContextKind.text, False),
    Variant("text-vision-tactile", "Text context, vision + tactile", ContextKind.text, True),
    Variant("oracle", "Oracle w/ GT text context", ContextKind.oracle, True),
)
ONEHOT = Variant("onehot", "Baseline w/ one-hot context", ContextKind.onehot, True)
ORACLE_VISION = Variant("oracle-vision", "Oracle w/ GT text context, vision only", ContextKind.oracle, False)
SPLITS = ("seen", "unseen")


def _sum_counts(docs: list[dict[str, Any]], key: str) -> dict[str, Any]:
    s = sum(d[key]["success"] for d in docs)
    t = sum(d[key]["total"] for d in docs)
    rates = [d[key]["rate"] for d in docs if d[key]["rate"] is not None]
    return {**count_block(s, t), "rate_std": round(float(np.std(rates)), 4) if rates else None}


def _table(task: str, variants: list[dict[str, Any]]) -> str:
    lines = [f"# Policy evaluation: {task}", "",
             "| Method | Strategy count | Strategy rate (95% CI) | Overall count | Overall rate (95% CI) |",
             "|---|---|---|---|---|"]
    for split in SPLITS:
        lines.append(f"| **{split.capitalize()} objects** | | | | |")
        for v in variants:
            s = v["summary"].get(split)
            if not s:
                continue
            d, o = s["decision"], s["overall"]

            def fmt(block: dict[str, Any]) -> str:
                if block["rate"] is None:
                    return "-"
                ci = block.get("ci95")
                return f"{block['rate']:.2f} ({ci[0]:.2f}-{ci[1]:.2f})" if ci else f"{block['rate']:.2f}"

            lines.append(f"| {v['label']} | {d['success']}/{d['total']} | {fmt(d)} | "
                         f"{o['success']}/{o['total']} | {fmt(o)} |")
    return "\n".join(lines) + "\n"


def non_preset_settings(preset: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """The ``section.field`` overrides whose value differs from the preset's (or the field's
    default), leaving out the observation (the experiment's) and the token (each configuration's):
    what tells this experiment's runs from the preset's. The report names them in its rows."""
    from dataclasses import MISSING, fields

    from tactilecli.policy.act.configuration import PRESETS, ACTConfig, PolicyTrainConfig

    def default_of(f: Any) -> Any:
        return f.default_factory() if f.default is MISSING and f.default_factory is not MISSING else f.default

    base = PRESETS.get(preset, {})
    defaults = {"model": {f.name: default_of(f) for f in fields(ACTConfig)},
                "train": {f.name: default_of(f) for f in fields(PolicyTrainConfig)}}
    out: dict[str, Any] = {}
    for key, value in sorted(to_jsonable(overrides).items()):
        section, _, name = str(key).partition(".")
        if key in ("model.obs", "model.use_vibro") or section not in defaults:
            continue
        ref = to_jsonable(base.get(section, {}).get(name, defaults[section].get(name)))
        if value != ref:
            out[key] = value
    return out


def representation_of(run: str | Path) -> dict[str, Any]:
    """Which representation run a configuration read: its resolved folder, the preset, seed, head
    and dataset of its ``config.json``, and the SHA-256 of ``model.safetensors`` (the identity that
    survives a moved or renamed folder; None where the run has no weights file)."""
    path = Path(run).resolve()
    cfg = read_json(path / "config.json")
    weights = path / "model.safetensors"
    digest = None
    if weights.is_file():
        with weights.open("rb") as fh:
            digest = hashlib.file_digest(fh, "sha256").hexdigest()
    return {"run": str(path), "preset": cfg.get("preset"), "seed": cfg.get("seed"),
            "head": (cfg.get("model") or {}).get("head"), "dataset": (cfg.get("data") or {}).get("dataset"),
            "weights_sha256": digest}


def run_policy_experiment(
    task: str,
    dataset: str | Path,
    out: str | Path,
    *,
    seeds: Sequence[int],
    rep: str | Path | None = None,
    ce_rep: str | Path | None = None,
    preset: str = "cpu",
    episodes: int = 30,
    overrides: dict[str, Any] | None = None,
    variants: list[str] | None = None,
    env_factory: Callable[..., Any] | None = None,
    on_progress: ProgressFn | None = None,
    obs: str | None = None,
) -> dict[str, Any]:
    """Train and evaluate the configurations; returns (and writes) ``DIR/experiment.json``.

    ``obs="state"`` trains every configuration on the camera-free state observation (preset
    ``state`` unless another than ``cpu`` is given); "vision only" rows then mean "no vibrotactile
    token"."""
    preset, overrides = resolve_obs(preset, obs, overrides)
    seeds = check_seeds(seeds)
    chosen = list(VARIANTS) + ([ONEHOT] if ce_rep is not None else [])
    if variants is not None:
        known = {v.name: v for v in (*chosen, ORACLE_VISION)}
        bad = [n for n in variants if n not in known]
        if bad:
            raise ConfigError(f"--variants {bad}: expected names among {', '.join(known)}")
        chosen = [known[n] for n in variants]
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    total = len(chosen) * len(seeds)
    done = 0
    results: list[dict[str, Any]] = []
    for v in chosen:
        per_seed: dict[str, Any] = {}
        reps: list[dict[str, Any]] = []
        for seed in seeds:
            run = root / "runs" / v.name / f"seed{seed}"
            ov = {**overrides, "model.use_vibro": v.vibro}
            rep_for = ce_rep if v.context is ContextKind.onehot else rep
            resume = (run / "config.json").is_file()
            train_policy(dataset, run, context=v.context, rep=None if v.context in (ContextKind.none, ContextKind.oracle) else rep_for,
                         preset=preset, seed=seed, overrides=ov, resume=resume)
            used = read_json(run / "config.json").get("rep")
            if used and all(r["run"] != str(Path(used).resolve()) for r in reps):
                reps.append(representation_of(used))
            per_seed[str(seed)] = {}
            for split in SPLITS:
                path = run / "rollouts" / f"{task}-{split}.json"
                doc = read_json(path) if path.is_file() else evaluate_policy(
                    run, task, episodes=episodes, objects=split, seed=1000 * seed, env_factory=env_factory)
                per_seed[str(seed)][split] = {"decision": doc["decision"], "overall": doc["overall"]}
            done += 1
            if on_progress is not None:
                on_progress(done, total, f"{v.name} seed {seed}")
        summary = {split: {"decision": _sum_counts([p[split] for p in per_seed.values()], "decision"),
                           "overall": _sum_counts([p[split] for p in per_seed.values()], "overall")}
                   for split in SPLITS}
        results.append({"name": v.name, "label": v.label, "context": v.context.value, "vibro": v.vibro,
                        "representation": reps[0] if len(reps) == 1 else (reps or None),
                        "per_seed": per_seed, "summary": summary})
        # the documents so far after every configuration: a stopped experiment keeps its table
        doc = {"kind": "policy-experiment", "task": task, "seeds": list(seeds), "preset": preset,
               "obs": overrides.get("model.obs", "vision"), "overrides": to_jsonable(overrides),
               "settings": non_preset_settings(preset, overrides),
               "episodes": episodes, "variants": results}
        write_json(root / "experiment.json", doc)
        (root / "table.md").write_text(_table(task, results))
    return doc
