"""The report's figures: matplotlib (Agg backend), one PNG per figure, nothing recomputed.

Every function takes already-aggregated numbers and a PNG path, draws, saves at a modest DPI
and closes the figure. Paper values, where passed, are drawn as black diamonds labelled
``paper (real robot)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tactilecli.labels import AXES, EP_ORDER, TRANSIT
from tactilecli.report.paper_numbers import PAPER_LABEL

__all__ = [
    "EP_COLOURS",
    "Curve",
    "accuracy_bars",
    "confusion_matrices",
    "ep_histogram",
    "stream_curves",
    "token_timeline",
    "training_curves",
    "vocab_bars",
]

DPI = 110
_COLS = (*AXES, "mean")
_COL_NAMES = {"content": "content", "fill": "fill level", "material": "material", "rigidity": "rigidity", "mean": "avg."}

EP_COLOURS: dict[str, str] = {
    **{ep.value: c for ep, c in zip(EP_ORDER, ("#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948"), strict=True)},
    TRANSIT: "#d9d9d9",
}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: Path) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI, bbox_inches="tight")
    _plt().close(fig)
    return out


# -- per-axis accuracy (paper figure 4 a-d, CE comparison) -------------------------------------

#: (mean, std or None, n seeds) per column.
Stat = tuple[float, float | None, int]


def accuracy_bars(
    variants: Sequence[tuple[str, dict[str, dict[str, Stat]]]],
    out: Path,
    *,
    title: str,
    paper: Sequence[dict[str, dict[str, tuple[float, float]]] | None] = (),
    splits: Sequence[str] = ("seen", "unseen"),
) -> Path:
    """Grouped bars: one panel per split, x = axes + average, one bar per variant.

    ``variants``: ``[(label, {split: {column: (mean, std, n)}})]``; error bars are +-1 sample std
    over seeds (absent for a single seed). ``paper[i]``: the paper's ``{split: {column: (mean,
    std)}}`` for variant ``i``, or ``None``.
    """
    plt = _plt()
    splits = [s for s in splits if any(s in v for _, v in variants)]
    fig, axs = plt.subplots(1, len(splits), figsize=(5.2 * len(splits), 3.6), squeeze=False, sharey=True)
    n = len(variants)
    width = 0.8 / max(n, 1)
    x = np.arange(len(_COLS))
    colours = plt.get_cmap("tab10")
    for ax, split in zip(axs[0], splits, strict=True):
        paper_drawn = False
        for i, (label, by_split) in enumerate(variants):
            stats = by_split.get(split, {})
            means = np.array([stats[c][0] if c in stats else np.nan for c in _COLS])
            stds = np.array([(stats[c][1] or 0.0) if c in stats and stats[c][1] is not None else 0.0 for c in _COLS])
            seeds = max((stats[c][2] for c in stats), default=0)
            pos = x - 0.4 + width * (i + 0.5)
            ax.bar(pos, means, width * 0.92, yerr=stds if seeds > 1 else None, capsize=2,
                   color=colours(i % 10), label=f"{label} (n={seeds})" if split == splits[0] else None)
            ref = paper[i] if i < len(paper) else None
            if ref and split in ref:
                pm = [ref[split][c][0] if c in ref[split] else np.nan for c in _COLS]
                ax.scatter(pos, pm, marker="D", s=14, color="black", zorder=3,
                           label=PAPER_LABEL if not paper_drawn and split == splits[0] else None)
                paper_drawn = True
        ax.set_xticks(x, [_COL_NAMES[c] for c in _COLS])
        ax.set_ylim(0, 1.05)
        ax.set_title(f"{split}")
        ax.grid(axis="y", alpha=0.3)
    axs[0][0].set_ylabel("accuracy")
    fig.suptitle(title)
    handles, labels = [], []
    for ax in axs[0]:
        h, lab = ax.get_legend_handles_labels()
        handles += h
        labels += lab
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=8, bbox_to_anchor=(0.5, -0.02 - 0.05 * (len(labels) // 4)))
    fig.tight_layout(rect=(0, 0.08 + 0.05 * (len(labels) // 4), 1, 1))
    return _save(fig, out)


# -- confusion matrices -----------------------------------------------------------------------


def confusion_matrices(matrices: dict[str, tuple[list[str], np.ndarray]], out: Path, *, title: str) -> Path:
    """One panel per axis: rows = true class, columns = predicted, counts and row-normalised colour."""
    plt = _plt()
    fig, axs = plt.subplots(1, len(matrices), figsize=(3.1 * len(matrices), 3.0), squeeze=False)
    for ax, (axis, (labels, m)) in zip(axs[0], matrices.items(), strict=True):
        m = np.asarray(m, dtype=float)
        rows = m.sum(axis=1, keepdims=True)
        norm = np.divide(m, rows, out=np.zeros_like(m), where=rows > 0)
        ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
        for (i, j), v in np.ndenumerate(m):
            ax.text(j, i, f"{int(v)}", ha="center", va="center", fontsize=8,
                    color="white" if norm[i, j] > 0.6 else "black")
        ax.set_xticks(range(len(labels)), labels, rotation=45, ha="right", fontsize=8)
        ax.set_yticks(range(len(labels)), labels, fontsize=8)
        ax.set_title(axis, fontsize=10)
        ax.set_xlabel("predicted", fontsize=8)
    axs[0][0].set_ylabel("true", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, out)


# -- training ---------------------------------------------------------------------------------


def training_curves(runs: Sequence[tuple[str, list[dict]]], out: Path) -> Path:
    """Loss and validation accuracy (axis average) per epoch, one line per run."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.2))
    for label, epochs in runs:
        ep = [e["epoch"] for e in epochs]
        a.plot(ep, [e.get("loss") if e.get("loss") is not None else np.nan for e in epochs], label=label)
        va = [(e.get("val_accuracy") or {}).get("mean") for e in epochs]
        b.plot(ep, [v if v is not None else np.nan for v in va], label=label)
    a.set_xlabel("epoch")
    a.set_ylabel("training loss")
    b.set_xlabel("epoch")
    b.set_ylabel("validation accuracy (avg.)")
    b.set_ylim(0, 1.05)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    if len(runs) <= 8:
        b.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, out)


# -- accuracy vs exploration time -------------------------------------------------------------


@dataclass(frozen=True)
class Curve:
    """A streaming-decode curve: x = fraction of the full exploration, mean and std over seeds."""

    label: str
    fraction: np.ndarray  # (n,)
    t_s: np.ndarray  # (n,) mean elapsed exploration time, seconds
    mean: np.ndarray  # (n,)
    std: np.ndarray  # (n,) zeros for one seed
    n_seeds: int


def stream_curves(curves_by_split: dict[str, list[Curve]], out: Path) -> Path:
    """Axis-average accuracy vs exploration time, mean line and +-1 std band, one panel per split."""
    plt = _plt()
    splits = list(curves_by_split)
    fig, axs = plt.subplots(1, len(splits), figsize=(4.8 * len(splits), 3.4), squeeze=False, sharey=True)
    colours = plt.get_cmap("tab10")
    for ax, split in zip(axs[0], splits, strict=True):
        for i, c in enumerate(curves_by_split[split]):
            ax.plot(c.fraction, c.mean, marker="o", ms=3, color=colours(i % 10), label=f"{c.label} (n={c.n_seeds})")
            if c.n_seeds > 1:
                ax.fill_between(c.fraction, c.mean - c.std, c.mean + c.std, color=colours(i % 10), alpha=0.2)
        ax.set_xlabel("fraction of full exploration time")
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.05)
        ax.set_title(split)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axs[0][0].set_ylabel("accuracy (avg. over axes)")
    fig.tight_layout()
    return _save(fig, out)


# -- open vocabulary --------------------------------------------------------------------------


def vocab_bars(
    rows: Sequence[tuple[str, dict[str, Stat]]],
    out: Path,
    *,
    paper: dict[str, tuple[float, float]] | None = None,
) -> Path:
    """Axis-average accuracy per decoding vocabulary, seen and unseen side by side.

    ``rows``: ``[(vocab, {split: (mean, std, n)})]``; ``paper``: ``{vocab: (seen, unseen)}``.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(1.6 + 1.5 * len(rows), 3.2))
    x = np.arange(len(rows))
    for k, (split, colour) in enumerate((("seen", "#4e79a7"), ("unseen", "#f28e2b"))):
        means = [r[1][split][0] if split in r[1] else np.nan for r in rows]
        stds = [(r[1][split][1] or 0.0) if split in r[1] else 0.0 for r in rows]
        spread = any(s > 0 for s in stds)  # single-seed figures: no error-bar stubs
        ax.bar(x + (k - 0.5) * 0.38, means, 0.36, yerr=stds if spread else None, capsize=2 if spread else 0,
               color=colour, label=split)
        if paper:
            pm = [paper.get(v, (np.nan, np.nan))[k] for v, _ in rows]
            ax.scatter(x + (k - 0.5) * 0.38, pm, marker="D", s=16, color="black", zorder=3,
                       label=PAPER_LABEL if k == 0 else None)
    ax.set_xticks(x, [v for v, _ in rows])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("accuracy (avg. over axes)")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)  # beside the bars
    fig.tight_layout()
    return _save(fig, out)


# -- token selection --------------------------------------------------------------------------


def token_timeline(
    trial_id: str,
    segments: Sequence[tuple[str, float, float]],
    streams: dict[str, tuple[np.ndarray, np.ndarray]],
    picked: Sequence[tuple[float, float, str]],
    out: Path,
) -> Path:
    """One trial: EP segments as coloured spans, its streams below, the selected windows marked.

    ``segments``: ``[(ep, start_s, end_s)]``; ``streams``: ``{name: (t_s (n,), value (n,))}``;
    ``picked``: ``[(start_s, end_s, ep)]`` of the windows the selector kept.
    """
    plt = _plt()
    n = 1 + len(streams)
    fig, axs = plt.subplots(n, 1, figsize=(10, 1.2 + 1.3 * n), sharex=True, squeeze=False,
                            gridspec_kw={"height_ratios": [0.7] + [1.0] * len(streams)})
    top = axs[0][0]
    for ep, a, b in segments:
        top.axvspan(a, b, color=EP_COLOURS.get(ep, EP_COLOURS[TRANSIT]), alpha=0.9)
        if ep != TRANSIT and b - a > 0:
            top.text((a + b) / 2, 0.5, ep, ha="center", va="center", fontsize=7)
    for a, b, _ in picked:
        top.plot([(a + b) / 2], [0.12], marker="v", color="black", ms=6)
    top.set_yticks([])
    top.set_ylim(0, 1)
    top.set_title(f"trial {trial_id}: EP segments, streams, selected windows (▼, shaded)", fontsize=9)
    for ax, (name, (t, v)) in zip((r[0] for r in axs[1:]), streams.items(), strict=True):
        ax.plot(t, v, lw=0.7, color="#333333")
        for a, b, ep in picked:
            ax.axvspan(a, b, color=EP_COLOURS.get(ep, "#999999"), alpha=0.35)
        ax.set_ylabel(name, fontsize=8)
        ax.grid(alpha=0.2)
    axs[-1][0].set_xlabel("time in trial (s)")
    fig.tight_layout()
    return _save(fig, out)


def ep_histogram(counts: dict[str, int], out: Path, *, title: str) -> Path:
    """How many selected tokens come from each EP (EP order, then transit)."""
    plt = _plt()
    names = [ep.value for ep in EP_ORDER] + ([TRANSIT] if counts.get(TRANSIT) else [])
    names += sorted(k for k in counts if k not in names)
    vals = [counts.get(k, 0) for k in names]
    total = max(sum(vals), 1)
    fig, ax = plt.subplots(figsize=(6.4, 3.0))
    ax.bar(names, [v / total for v in vals], color=[EP_COLOURS.get(k, "#999999") for k in names])
    for i, v in enumerate(vals):
        ax.text(i, v / total + 0.01, str(v), ha="center", fontsize=7)
    ax.set_ylabel("share of selected tokens")
    ax.set_title(title, fontsize=10)
    ax.tick_params(axis="x", labelrotation=20, labelsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return _save(fig, out)
