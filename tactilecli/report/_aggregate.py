"""Pooling numbers the stages wrote over seeds: mean and sample std, nothing recomputed.

A metric is only ever read from a stage's JSON; pooling over seeds (mean, sample standard
deviation with ``ddof=1``, as the paper's error bars) and summing confusion counts is all done here.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable
from typing import Any

import numpy as np

from tactilecli.labels import AXES
from tactilecli.report._inputs import Run
from tactilecli.report.figures import Curve

__all__ = ["COLUMNS", "group_runs", "mean_std", "pool_accuracies", "pool_confusion", "pool_streams", "variant_stats"]

COLUMNS: tuple[str, ...] = (*AXES, "mean")

#: (mean, std or None, n)
Stat = tuple[float, float | None, int]


def mean_std(values: Iterable[float | None]) -> Stat | None:
    vals = [float(v) for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if not vals:
        return None
    std = float(np.std(vals, ddof=1)) if len(vals) > 1 else None
    return float(np.mean(vals)), std, len(vals)


def group_runs(runs: Iterable[Run]) -> dict[str, list[Run]]:
    """Runs by label (``DIR/<variant>/seed<k>`` runs share the variant's label), in input order."""
    groups: dict[str, list[Run]] = defaultdict(list)
    for r in runs:
        groups[r.label].append(r)
    return dict(groups)


def pool_accuracies(docs: list[dict[str, Any]], key: str = "accuracy") -> dict[str, Stat]:
    """``{column: (mean, std, n)}`` over several documents' ``key`` accuracies (one per seed)."""
    out: dict[str, Stat] = {}
    for col in COLUMNS:
        s = mean_std((d.get(key) or {}).get(col) for d in docs)
        if s is not None:
            out[col] = s
    return out


def pool_confusion(docs: list[dict[str, Any]]) -> dict[str, tuple[list[str], np.ndarray]]:
    """Confusion counts summed over seeds, per axis (documents whose labels differ are skipped)."""
    out: dict[str, tuple[list[str], np.ndarray]] = {}
    for d in docs:
        for axis, cm in (d.get("confusion") or {}).items():
            labels = list(cm["labels"])
            m = np.asarray(cm["matrix"], dtype=np.int64)
            if m.shape != (len(labels), len(labels)):
                continue
            if axis not in out:
                out[axis] = (labels, m.copy())
            elif out[axis][0] == labels:
                out[axis] = (labels, out[axis][1] + m)
    order = [a for a in AXES if a in out] + [a for a in out if a not in AXES]
    return {a: out[a] for a in order}


def variant_stats(variant: dict[str, Any]) -> dict[str, dict[str, Stat]]:
    """An experiment variant's ``{split: {column: (mean, std, n)}}``: its summary, else its per-seed values."""
    per_seed = variant.get("per_seed") or {}
    n = len(per_seed)
    out: dict[str, dict[str, Stat]] = {}
    for split in ("seen", "unseen"):
        stats: dict[str, Stat] = {}
        summary = (variant.get("summary") or {}).get(split) or {}
        for col in COLUMNS:
            if col in summary and summary[col].get("mean") is not None:
                std = summary[col].get("std")
                stats[col] = (float(summary[col]["mean"]), None if std is None or n == 1 else float(std), max(n, 1))
            else:
                s = mean_std((seed.get(split) or {}).get(col) for seed in per_seed.values())
                if s is not None:
                    stats[col] = s
        if stats:
            out[split] = stats
    return out


def _stream_mean(acc: dict[str, Any]) -> float | None:
    if acc.get("mean") is not None:
        return float(acc["mean"])
    vals = [acc[a] for a in AXES if acc.get(a) is not None]
    return float(np.mean(vals)) if vals else None


def pool_streams(label: str, docs: list[dict[str, Any]]) -> Curve | None:
    """One curve over seeds: points aligned by position (decoding every ``every_s``, then at the end)."""
    series = []
    for d in docs:
        pts = d["points"]
        t = np.array([float(p["t_s"]) for p in pts])
        frac = np.array([np.nan if p.get("fraction") is None else float(p["fraction"]) for p in pts])
        if np.isnan(frac).any():
            frac = t / t.max() if t.max() > 0 else np.ones_like(t)
        acc = np.array([np.nan if (m := _stream_mean(p["accuracy"])) is None else m for p in pts])
        series.append((t, frac, acc))
    if not series:
        return None
    n = min(len(s[0]) for s in series)
    t = np.mean([s[0][:n] for s in series], axis=0)
    frac = np.mean([s[1][:n] for s in series], axis=0)
    accs = np.stack([s[2][:n] for s in series])
    mean = np.nanmean(accs, axis=0)
    std = np.nanstd(accs, axis=0, ddof=1) if len(series) > 1 else np.zeros(n)
    return Curve(label, frac, t, mean, std, len(series))
