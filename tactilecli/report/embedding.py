"""The embedding figure: a 2-D layout of object embeddings with the text anchors, one panel per axis.

Reads ``RUN/embed/<split>.parquet`` (``trial_id``, labels, ``embedding`` list<float32>, optionally
``embedding_<axis>`` per-axis projections) and ``RUN/anchors.safetensors`` (the anchors in the object
space that train-rep stored; nothing is recomputed from the model). The layout is UMAP
from :data:`UMAP_FROM_POINTS` points up, t-SNE (scikit-learn) below, since UMAP's numba JIT
costs tens of seconds per process, and PCA below :data:`MIN_UMAP_POINTS`; each panel's title
names its method and the report's notes say when it is not UMAP. umap-learn is imported only
when it is used.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.errors import ConfigError
from tactilecli.labels import AXES, AXIS_CLASSES

__all__ = ["EmbedTable", "embedding_figure", "read_anchors", "read_embed_table", "text_space_only"]

#: UMAP neighbourhood size for many points; reduced to fit fewer.
N_NEIGHBORS = 15
#: Modest optimisation length: the figure is for looking at, not for benchmarking UMAP.
N_EPOCHS = 200
#: Below this many points UMAP's spectral layout is unreliable; PCA is drawn instead.
MIN_UMAP_POINTS = 6
#: Below this many points the layout is t-SNE (scikit-learn, compiled ahead of time): UMAP's
#: numba JIT costs 25 s (cached) to 90 s (first run) of CPU per report process on the 2-core
#: box, while t-SNE lays out a few hundred points in about a second. UMAP from here up.
UMAP_FROM_POINTS = 2000


@dataclass
class EmbedTable:
    """One split's embeddings. ``vectors[axis]``: float32 (N, D) used for that axis' panel."""

    path: Path
    trial_ids: list[str]
    labels: dict[str, list[str | None]]  # axis -> N labels
    vectors: dict[str, np.ndarray]
    selected: list[Any] | None  # per trial: the parquet's selected-token value, as read


def _labels_from_row(value: Any) -> dict[str, Any]:
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except json.JSONDecodeError:
            return {}
    if isinstance(value, dict):
        return value
    return {}


def read_embed_table(path: Path) -> EmbedTable:
    """Read one embedding Parquet file into :class:`EmbedTable`."""
    import pandas as pd

    try:
        df = pd.read_parquet(path)
    except Exception as exc:
        raise ConfigError(f"{path}: cannot read the embedding table ({type(exc).__name__}: {exc})") from exc
    n = len(df)
    if n == 0:
        raise ConfigError(f"{path}: the embedding table has no rows (expected one row per trial)")
    labels: dict[str, list[str | None]] = {}
    parsed = [_labels_from_row(v) for v in df["labels"]] if "labels" in df.columns else [{}] * n
    for axis in AXES:
        if axis in df.columns:
            labels[axis] = [None if v is None else str(v) for v in df[axis]]
        else:
            labels[axis] = [None if p.get(axis) is None else str(p.get(axis)) for p in parsed]
    vectors: dict[str, np.ndarray] = {}
    for axis in AXES:
        col = f"embedding_{axis}" if f"embedding_{axis}" in df.columns else "embedding"
        if col not in df.columns:
            continue
        try:
            arr = np.stack([np.asarray(v, dtype=np.float32) for v in df[col]])
        except ValueError as exc:
            raise ConfigError(f"{path}: column {col!r} holds vectors of different lengths ({exc})") from exc
        if arr.ndim != 2:
            raise ConfigError(f"{path}: column {col!r} has shape {arr.shape}, expected (n_trials, dim)")
        if not np.all(np.isfinite(arr)):
            raise ConfigError(f"{path}: column {col!r} holds NaN or infinite values")
        vectors[axis] = arr
    sel_col = next((c for c in ("selected_tokens", "selected", "tokens", "selected_windows") if c in df.columns), None)
    selected = list(df[sel_col]) if sel_col else None
    return EmbedTable(path, [str(t) for t in df["trial_id"]], labels, vectors, selected)


def read_anchors(path: Path) -> dict[str, tuple[list[str], np.ndarray]]:
    """Text anchors per axis in the object space, as the run stored them: ``{axis: (classes, float32 (C, D))}``.

    Accepted tensors in ``anchors.safetensors``: ``object.<axis>`` (C, d_obj), what ``train-rep``
    writes beside the 384-d ``text.<axis>``; ``<axis>`` (C, D); or ``<axis>/<class>`` (also
    ``.``/``:``) with shape (D,) or (n_prompts, D), prompts averaged. ``C`` follows ``AXIS_CLASSES``.
    Text-space anchors alone (``text.<axis>``, a run written before train-rep stored
    ``object.<axis>``) are not mapped: the report reads what the run wrote and never rebuilds the
    model's projection (:func:`text_space_only` tells the caller). Unrecognised layouts give an
    empty result (the figure then shows the objects only).
    """
    from safetensors.numpy import load_file

    try:
        tensors = load_file(str(path))
    except Exception as exc:
        raise ConfigError(f"{path}: not a safetensors file ({type(exc).__name__}: {exc})") from exc
    out: dict[str, tuple[list[str], np.ndarray]] = {}
    for axis in AXES:
        classes = list(AXIS_CLASSES[axis])

        def full(t: np.ndarray | None, n: int = len(classes)) -> bool:
            return t is not None and t.ndim == 2 and t.shape[0] == n

        if full(tensors.get(f"object.{axis}")):
            out[axis] = (classes, tensors[f"object.{axis}"].astype(np.float32))
            continue
        if full(tensors.get(axis)):
            out[axis] = (classes, tensors[axis].astype(np.float32))
            continue
        found, vecs = [], []
        for cls in classes:
            for sep in ("/", ".", ":"):
                t = tensors.get(f"{axis}{sep}{cls}")
                if t is not None:
                    found.append(cls)
                    vecs.append(t.astype(np.float32).reshape(-1, t.shape[-1]).mean(axis=0))
                    break
        if found:
            out[axis] = (found, np.stack(vecs))
    return out


def text_space_only(path: Path) -> bool:
    """True when ``anchors.safetensors`` holds ``text.<axis>`` anchors but none in the object space."""
    from safetensors import safe_open

    try:
        with safe_open(str(path), framework="numpy") as f:
            keys = set(f.keys())
    except Exception as exc:
        raise ConfigError(f"{path}: not a safetensors file ({type(exc).__name__}: {exc})") from exc
    return any(f"text.{a}" in keys for a in AXES) and not any(f"object.{a}" in keys for a in AXES)


def _project(x: np.ndarray, seed: int) -> tuple[np.ndarray, str]:
    """2-D layout of the rows of ``x`` (cosine geometry): UMAP, or PCA when there are too few rows."""
    xn = x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)
    n = xn.shape[0]
    if n < MIN_UMAP_POINTS:
        centred = xn - xn.mean(axis=0)
        if n < 2 or not np.any(centred):
            return np.zeros((n, 2)), "PCA"
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        proj = centred @ vt[:2].T
        if proj.shape[1] < 2:
            proj = np.pad(proj, ((0, 0), (0, 2 - proj.shape[1])))
        return proj, "PCA (too few points for UMAP)"
    import warnings

    if n < UMAP_FROM_POINTS:
        from sklearn.manifold import TSNE
        from threadpoolctl import threadpool_limits

        # One OpenMP thread: Barnes-Hut's threads spin on a busy machine (15 s of CPU instead of 0.4 s).
        with warnings.catch_warnings(), threadpool_limits(1):
            warnings.simplefilter("ignore")
            tsne = TSNE(n_components=2, perplexity=float(min(30.0, max(1.0, (n - 1) / 3))), init="pca",
                        random_state=seed, metric="euclidean")
            return np.asarray(tsne.fit_transform(xn)), "t-SNE"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import umap

        reducer = umap.UMAP(
            n_neighbors=max(2, min(N_NEIGHBORS, n - 1)),
            n_components=2,
            metric="euclidean",  # on unit vectors: monotone in cosine distance
            n_epochs=N_EPOCHS,
            init="random" if n < 4 * N_NEIGHBORS else "spectral",
            random_state=seed,
            min_dist=0.2,
        )
        return np.asarray(reducer.fit_transform(xn)), "UMAP"


def _label_anchors(ax: Any, texts: list[str], points: np.ndarray) -> None:
    """Anchor labels that do not overlap: each placed beside its star, moved down a line (with a
    leader line) while its estimated box meets one already placed. Boxes in axes fractions."""
    if not texts:
        return
    ax.autoscale_view()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    fx = (points[:, 0] - x0) / ((x1 - x0) or 1.0)
    fy = (points[:, 1] - y0) / ((y1 - y0) or 1.0)
    line, char = 0.075, 0.022  # fontsize 8 in a ~3 inch panel
    placed: list[tuple[float, float, float, float]] = []
    for k in np.argsort(-fy, kind="stable"):
        w = char * len(texts[k])
        tx = min(float(fx[k]) + 0.03, 1.0 - w)
        ty = float(fy[k]) + 0.02
        for _ in range(40):
            box = (tx, ty, tx + w, ty + line)
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in placed):
                break
            ty -= line
        placed.append((tx, ty, tx + w, ty + line))
        moved = abs(ty - (float(fy[k]) + 0.02)) > 1e-9
        ax.annotate(texts[k], (float(points[k, 0]), float(points[k, 1])), xytext=(tx, ty), textcoords="axes fraction",
                    fontsize=8, weight="bold", annotation_clip=False,
                    arrowprops={"arrowstyle": "-", "lw": 0.5, "color": "0.4"} if moved else None)


def embedding_figure(table: EmbedTable, anchors: dict[str, tuple[list[str], np.ndarray]], out: Path, *, title: str, seed: int = 0) -> tuple[Path, list[str]]:
    """Draw one panel per axis; return the PNG path and notes (dimension mismatches, fallbacks)."""
    from tactilecli.report.figures import _plt, _save

    plt = _plt()
    axes = [a for a in AXES if a in table.vectors]
    notes: list[str] = []
    fig, axs = plt.subplots(1, len(axes), figsize=(3.4 * len(axes), 3.4), squeeze=False)
    cmap = plt.get_cmap("tab10")
    for ax, axis in zip(axs[0], axes, strict=True):
        obj = table.vectors[axis]
        classes, anc = anchors.get(axis, ([], np.zeros((0, obj.shape[1]), np.float32)))
        if anc.shape[0] and anc.shape[1] != obj.shape[1]:
            notes.append(f"{axis}: anchors have dimension {anc.shape[1]}, embeddings {obj.shape[1]}; anchors not drawn")
            classes, anc = [], np.zeros((0, obj.shape[1]), np.float32)
        xy, method = _project(np.concatenate([obj, anc]) if anc.shape[0] else obj, seed)
        if method == "t-SNE":
            notes.append(f"{axis}: t-SNE layout, not UMAP (fewer than {UMAP_FROM_POINTS} points: UMAP's "
                         "numba JIT would cost more than the figure)")
        elif method != "UMAP":
            notes.append(f"{axis}: {method}")
        labels = table.labels.get(axis) or [None] * len(obj)
        order = list(AXIS_CLASSES[axis])
        extra = sorted({lab for lab in labels if lab is not None and lab not in order})
        palette = {c: cmap(i % 10) for i, c in enumerate(order + extra)}
        for cls in order + extra + [None]:
            idx = [i for i, lab in enumerate(labels) if lab == cls]
            if not idx:
                continue
            ax.scatter(xy[idx, 0], xy[idx, 1], s=16, alpha=0.8,
                       color=palette.get(cls, "#999999") if cls else "#999999", label=cls or "unlabelled")
        for k, cls in enumerate(classes):
            p = xy[len(obj) + k]
            ax.scatter([p[0]], [p[1]], marker="*", s=180, color=palette.get(cls, "#999999"), edgecolor="black", zorder=4)
        _label_anchors(ax, [f'"{c}"' for c in classes], xy[len(obj):len(obj) + len(classes)])
        ax.set_title(f"{axis} ({method})", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.legend(fontsize=6, loc="best")
    fig.suptitle(title + ("  (★ = text anchor)" if anchors else ""), fontsize=10)
    fig.tight_layout()
    return _save(fig, out), notes
