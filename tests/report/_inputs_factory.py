"""Writers of small, realistic result files in the documented shapes (docs/architecture.md).

The report is built only from these files, so tests write them here the way the stages do:
``RUN/metrics.json``, ``RUN/eval/<split>.json``, ``RUN/decode/<vocab>-<split>.json``,
``RUN/stream/<split>.json``, ``RUN/embed/<split>.parquet``, ``RUN/anchors.safetensors``,
``RUN/rollouts/<task>-<objects>.json`` and ``DIR/experiment.json``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.labels import AXES, AXIS_CLASSES, EP_ORDER

DIM = 16


def _acc(rng: np.random.Generator, base: float) -> dict[str, float]:
    acc = {a: float(np.clip(base + rng.normal(0, 0.05), 0, 1)) for a in AXES}
    acc["mean"] = float(np.mean([acc[a] for a in AXES]))
    return acc


def _confusion(rng: np.random.Generator, n: int = 27) -> dict[str, Any]:
    out = {}
    for axis, classes in AXIS_CLASSES.items():
        k = len(classes)
        m = np.zeros((k, k), dtype=int)
        for _ in range(n):
            t = int(rng.integers(k))
            p = t if rng.random() < 0.8 else int(rng.integers(k))
            m[t, p] += 1
        out[axis] = {"labels": list(classes), "matrix": m.tolist()}
    return out


def write_json(path: Path, doc: Any) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1))
    return path


def anchor_vectors() -> dict[str, np.ndarray]:
    """Text anchors per axis (n_classes, DIM), unit vectors, fixed."""
    rng = np.random.default_rng(1234)
    out = {}
    for axis, classes in AXIS_CLASSES.items():
        v = rng.normal(size=(len(classes), DIM)).astype(np.float32)
        out[axis] = v / np.linalg.norm(v, axis=1, keepdims=True)
    return out


def write_embed(path: Path, n_trials: int, rng: np.random.Generator, *, tokens: str = "records") -> Path:
    import pandas as pd

    anchors = anchor_vectors()
    rows = []
    for i in range(n_trials):
        labels = {a: AXIS_CLASSES[a][int(rng.integers(len(AXIS_CLASSES[a])))] for a in AXES}
        emb = sum(anchors[a][AXIS_CLASSES[a].index(labels[a])] for a in AXES) + rng.normal(0, 0.2, DIM)
        picked = sorted(rng.choice(60, size=8, replace=False).tolist())
        if tokens == "records":
            sel = [{"window_index": int(w), "ep": EP_ORDER[w // 10].value, "start_s": w * 0.25, "end_s": w * 0.25 + 0.5}
                   for w in picked]
        else:
            sel = [int(w) for w in picked]
        rows.append({"trial_id": f"trial{i:03d}", **labels, "embedding": emb.astype(np.float32).tolist(), "selected_tokens": sel})
    path.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_parquet(path)
    return path


def write_anchors(path: Path) -> Path:
    from safetensors.numpy import save_file

    save_file(anchor_vectors(), str(path))
    return path


def write_run(
    run: Path,
    *,
    seed: int = 0,
    base: float = 0.8,
    embed: bool = False,
    n_embed: int = 24,
    stream: bool = True,
    decode: bool = True,
    rollouts: bool = False,
    metrics: bool = True,
) -> Path:
    """A representation run folder with every result the report reads."""
    rng = np.random.default_rng(seed)
    if metrics:
        epochs = [{"epoch": e, "loss": 1.0 / (e + 1), "lr": 1e-4, "val_accuracy": _acc(rng, base - 0.2 + 0.04 * e),
                   "time_s": 1.5} for e in range(6)]
        write_json(run / "metrics.json", {"kind": "train-rep", "epochs": epochs})
    for split, b in (("seen", base), ("unseen", base - 0.1)):
        write_json(run / "eval" / f"{split}.json", {
            "kind": "evaluation", "split": split, "n_trials": 27, "accuracy": _acc(rng, b),
            "majority_baseline": _acc(rng, 0.4), "confusion": _confusion(rng)})
        if decode:
            for vocab, d in (("paraphrases", 0.05), ("strict", 0.08)):
                write_json(run / "decode" / f"{vocab}-{split}.json", {
                    "kind": "decode", "vocab": vocab, "split": split, "accuracy": _acc(rng, b - d),
                    "trials": [{"trial_id": "trial000", "content": {"true": "empty", "pred": "empty", "prompt": "hollow", "margin": 0.1}}]})
        if stream:
            pts = [{"t_s": 15.0 * (k + 1), "fraction": (k + 1) / 8, "accuracy": _acc(rng, b * (0.5 + 0.5 * (k + 1) / 8))}
                   for k in range(8)]
            write_json(run / "stream" / f"{split}.json", {"kind": "stream", "split": split, "every_s": 15.0, "points": pts})
        if embed:
            write_embed(run / "embed" / f"{split}.parquet", n_embed, rng)
    if embed:
        write_anchors(run / "anchors.safetensors")
    if rollouts:
        for objects in ("seen", "unseen"):
            for ctx, rate in (("none", 0.4), ("text", 0.9)):
                succ = int(round(54 * rate))
                write_json(run / "rollouts" / f"rearrange-{objects}-{ctx}.json", {
                    "kind": "policy-evaluation", "task": "rearrange", "objects": objects, "context": ctx, "episodes": 18,
                    "decision": {"success": succ, "total": 54, "rate": succ / 54},
                    "overall": {"success": succ - 5, "total": 54, "rate": (succ - 5) / 54},
                    "per_strategy": {"top-grasp-recycle": {"decision": {"success": 10, "total": 12, "rate": 10 / 12},
                                                           "overall": {"success": 9, "total": 12, "rate": 0.75}}}})
    write_json(run / "config.json", {"model": {"dim": DIM}, "data": {"dataset": str(run / "no-such-dataset")}, "seed": seed})
    return run


def write_experiment(root: Path, *, suite: str = "modality", variants: tuple[str, ...] = ("vib", "vib_force", "ours"),
                     seeds: tuple[int, ...] = (0, 1, 2), runs: bool = False) -> Path:
    """``DIR/experiment.json`` (and optionally the per-seed runs under DIR/runs/)."""
    rng = np.random.default_rng(7)
    docs = []
    for i, name in enumerate(variants):
        per_seed = {str(s): {"seen": _acc(rng, 0.7 + 0.05 * i), "unseen": _acc(rng, 0.6 + 0.05 * i)} for s in seeds}
        summary = {}
        for split in ("seen", "unseen"):
            summary[split] = {c: {"mean": float(np.mean([per_seed[str(s)][split][c] for s in seeds])),
                                  "std": float(np.std([per_seed[str(s)][split][c] for s in seeds], ddof=1))}
                              for c in (*AXES, "mean")}
        docs.append({"name": name, "label": name.replace("_", " + "), "per_seed": per_seed, "summary": summary})
        if runs:
            for s in seeds:
                write_run(root / "runs" / name / f"seed{s}", seed=s, base=0.7 + 0.05 * i, decode=False, metrics=False)
    write_json(root / "experiment.json", {"kind": "experiment", "suite": suite, "seeds": list(seeds), "variants": docs})
    (root / "table.md").write_text("| variant |\n|---|\n")
    return root


def write_policy_experiment(root: Path, *, task: str = "rearrange-coffee", seeds: tuple[int, ...] = (0, 1)) -> Path:
    """``DIR/experiment.json`` of kind ``policy-experiment`` (counts summed over seeds)."""
    variants = []
    for name, label, ctx, vibro, rate in (("none", "Baseline w/o context", "none", True, 0.5),
                                          ("text-vision", "Text context, vision only", "text", False, 0.8),
                                          ("text-vision-tactile", "Text context, vision + tactile", "text", True, 0.9)):
        total = 15 * len(seeds)
        succ = int(round(total * rate))
        summary = {"seen": {"decision": {"success": succ, "total": total, "rate": succ / total},
                            "overall": {"success": succ - 2, "total": total, "rate": (succ - 2) / total}}}
        variants.append({"name": name, "label": label, "context": ctx, "vibro": vibro, "per_seed": {}, "summary": summary})
    write_json(root / "experiment.json", {"kind": "policy-experiment", "task": task, "seeds": list(seeds),
                                          "preset": "cpu", "episodes": 5, "variants": variants})
    return root
