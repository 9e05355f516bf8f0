"""Object-context providers: what vector the policy is conditioned on, in training and rollout.

One provider per :class:`ContextKind` (paper section 4.4 and Appendix E):

========== ================================================ ============================================
kind       training (from the demonstration's true labels)   rollout (from a fresh exploration)
========== ================================================ ============================================
none       nothing (position only)                            nothing
no-position tactile embedding sampled from the rep run's      tactile embedding of the exploration
           precomputed embeddings with matching properties
tactile    as no-position                                     as no-position
text       mean of the true properties' text anchors          mean of the *decoded* properties' anchors
onehot     one-hot of the true properties (12 = 4+3+3+2)      one-hot of the CE baseline's predictions
oracle     mean of the true properties' text anchors          mean of the true properties' anchors
========== ================================================ ============================================

Text anchors are the all-MiniLM-L6-v2 embeddings (tactilecli.text) of the paper's training
prompts, one per class (the mean of that class's prompts, l2-normalised); a run stores the
anchors it trained with in ``RUN/context.safetensors`` and a rollout reads them from there.
The representation run (``--rep RUN``) supplies the precomputed tactile embeddings
(``RUN/embed/*.parquet``) and, at rollout, the ``ingest`` ->
``embed``/``decode`` pipeline for a fresh exploration recording (tactilecli.dataset and
tactilecli.evaluate, the contracts of docs/architecture.md). Those calls are isolated in
:class:`RepRun` so this module is the only place that knows the representation run's files.
"""

from __future__ import annotations

import json
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.errors import ModelError
from tactilecli.labels import AXES, AXIS_CLASSES, EP_ORDER
from tactilecli.policy.act.configuration import ContextKind

__all__ = ["ContextProvider", "RepRun", "make_provider", "onehot", "text_anchors"]

ONEHOT_DIM = sum(len(v) for v in AXIS_CLASSES.values())


def onehot(labels: dict[str, str]) -> np.ndarray:
    """float32 (12,) concatenated one-hot per axis in :data:`AXES` order."""
    parts = []
    for axis in AXES:
        vec = np.zeros(len(AXIS_CLASSES[axis]), np.float32)
        value = labels.get(axis)
        if value not in AXIS_CLASSES[axis]:
            raise ModelError(f"object label {axis}={value!r}: expected one of {', '.join(AXIS_CLASSES[axis])}")
        vec[AXIS_CLASSES[axis].index(value)] = 1.0
        parts.append(vec)
    return np.concatenate(parts)


def text_anchors() -> dict[str, np.ndarray]:
    """Per axis float32 (n_classes, 384): mean of each class's training-prompt embeddings, l2-normalised."""
    from tactilecli.text import TRAINING_PROMPTS, embed_texts

    out: dict[str, np.ndarray] = {}
    for axis in AXES:
        rows = []
        for cls in AXIS_CLASSES[axis]:
            v = embed_texts(list(TRAINING_PROMPTS[axis][cls])).mean(axis=0)
            rows.append(v / max(float(np.linalg.norm(v)), 1e-12))
        out[axis] = np.stack(rows).astype(np.float32)
    return out


def _labels_key(labels: dict[str, str]) -> tuple[str, ...]:
    return tuple(str(labels.get(axis)) for axis in AXES)


class RepRun:
    """Read-only view of a representation run folder (``train-rep --out RUN``)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not (self.path / "config.json").is_file():
            raise ModelError(f"--rep {self.path}: no config.json: expected a representation run (tactilecli train-rep)")
        try:
            self.config: dict[str, Any] = json.loads((self.path / "config.json").read_text())
        except json.JSONDecodeError as exc:
            raise ModelError(f"{self.path / 'config.json'}: invalid JSON ({exc.msg})") from exc

    # -- files --------------------------------------------------------------------------------
    def embedding_bank(self) -> tuple[list[tuple[str, ...]], np.ndarray]:
        """Precomputed object embeddings: (labels key per row, float32 (N, E)) from RUN/embed/*.parquet."""
        import pandas as pd

        files = sorted((self.path / "embed").glob("*.parquet"))
        if not files:
            raise ModelError(
                f"{self.path / 'embed'}: no embeddings: run `tactilecli embed {self.path} DATASET --split train` first"
            )
        keys: list[tuple[str, ...]] = []
        rows: list[np.ndarray] = []
        for f in files:
            try:
                df = pd.read_parquet(f)
            except Exception as exc:
                raise ModelError(f"{f}: unreadable parquet ({exc})") from exc
            if "embedding" not in df.columns:
                raise ModelError(f"{f}: no 'embedding' column: expected trial_id, labels, embedding")
            for _, row in df.iterrows():
                keys.append(_labels_key(self._row_labels(row, f)))
                rows.append(np.asarray(row["embedding"], np.float32))
        return keys, np.stack(rows)

    @staticmethod
    def _row_labels(row: Any, source: Path) -> dict[str, str]:
        if all(axis in row.index for axis in AXES):
            return {axis: str(row[axis]) for axis in AXES}
        labels = row.get("labels")
        if isinstance(labels, str):
            labels = json.loads(labels)
        if isinstance(labels, dict) and all(axis in labels for axis in AXES):
            return {axis: str(labels[axis]) for axis in AXES}
        raise ModelError(f"{source}: a row has no labels for {list(AXES)}: expected label columns or a labels map")

    def favoured_eps(self) -> list[str] | None:
        """The EPs the token learner selects from, most-selected first; None when the run names none.

        Read from ``config.json`` key ``favoured_eps`` or counted from the ``selected`` column
        (list of {rank, ep, ...}) of ``RUN/embed/*.parquet``: the EPs holding at least 10% of
        the selected tokens.
        """
        eps = self.config.get("favoured_eps")
        if isinstance(eps, list) and eps:
            return [str(e) for e in eps]
        import pandas as pd

        counts: Counter[str] = Counter()
        for f in sorted((self.path / "embed").glob("*.parquet")):
            df = pd.read_parquet(f)
            col = next((c for c in ("selected", "selected_eps", "selected_tokens") if c in df.columns), None)
            if col is None:
                continue
            for value in df[col]:
                for item in (value if value is not None else []):
                    name = item.get("ep") if isinstance(item, dict) else item
                    if name in {e.value for e in EP_ORDER}:
                        counts[str(name)] += 1
        total = sum(counts.values())
        if not total:
            return None
        return [ep for ep, n in counts.most_common() if n >= 0.1 * total]

    # -- inference on a fresh exploration ------------------------------------------------------
    def infer(self, recording: Path, *, eps: list[str] | None, need: str) -> dict[str, Any]:
        """Object context of one exploration recording: ``{"embedding": (E,), "pred": {axis: class}}``.

        ``need`` is ``"embedding"`` or ``"pred"``. Runs ingest -> embed / decode in a temporary folder.
        """
        import pandas as pd

        from tactilecli.dataset import ingest
        from tactilecli.evaluate import decode, embed

        with tempfile.TemporaryDirectory(prefix="tactilecli-ctx-") as tmp:
            ds = Path(tmp) / "dataset"
            ingest([recording], ds, split="eval")
            if need == "embedding":
                out = embed(self.path, ds, split="eval", out=Path(tmp) / "embed.parquet")
                df = pd.read_parquet(out)
                return {"embedding": np.asarray(df["embedding"].iloc[0], np.float32)}
            result = decode(self.path, ds, split="eval", eps=eps)
            trial = result["trials"][0]
            return {"pred": {axis: str(trial[axis]["pred"]) for axis in AXES}}


@dataclass
class ContextProvider:
    """Turns object labels (training) or an exploration (rollout) into a context vector (dim,)."""

    kind: ContextKind
    dim: int
    rep: RepRun | None = None
    anchors: dict[str, np.ndarray] | None = None
    bank_keys: list[tuple[str, ...]] = field(default_factory=list)
    bank: np.ndarray | None = None

    def _text(self, labels: dict[str, str]) -> np.ndarray:
        assert self.anchors is not None
        vecs = []
        for axis in AXES:
            if labels.get(axis) not in AXIS_CLASSES[axis]:
                raise ModelError(f"object label {axis}={labels.get(axis)!r}: expected one of {', '.join(AXIS_CLASSES[axis])}")
            vecs.append(self.anchors[axis][AXIS_CLASSES[axis].index(labels[axis])])
        return np.mean(vecs, axis=0).astype(np.float32)

    def _sample_tactile(self, labels: dict[str, str], rng: np.random.Generator) -> np.ndarray:
        assert self.bank is not None
        key = _labels_key(labels)
        scores = np.array([sum(a == b for a, b in zip(k, key, strict=True)) for k in self.bank_keys])
        best = np.flatnonzero(scores == scores.max())  # exact matches where there are any
        return self.bank[int(rng.choice(best))]

    def training(self, labels: dict[str, str], rng: np.random.Generator) -> np.ndarray:
        """Context for a demonstration of an object with these true labels."""
        if self.kind is ContextKind.none:
            return np.zeros(0, np.float32)
        if self.kind in (ContextKind.tactile, ContextKind.no_position):
            return self._sample_tactile(labels, rng)
        if self.kind is ContextKind.onehot:
            return onehot(labels)
        return self._text(labels)

    def missing_matches(self, label_sets: list[dict[str, str]]) -> list[tuple[str, ...]]:
        """Label combinations of the demos with no exactly matching precomputed embedding."""
        if self.kind not in (ContextKind.tactile, ContextKind.no_position):
            return []
        have = set(self.bank_keys)
        return sorted({_labels_key(l) for l in label_sets} - have)

    def rollout(self, exploration: Path | None, true_labels: dict[str, str], *, eps: list[str] | None) -> tuple[np.ndarray, dict[str, Any]]:
        """Context at deployment and what was inferred (never the label, except for ``oracle``)."""
        if self.kind is ContextKind.none:
            return np.zeros(0, np.float32), {}
        if self.kind is ContextKind.oracle:
            return self._text(true_labels), {"pred": dict(true_labels)}
        assert self.rep is not None and exploration is not None
        if self.kind in (ContextKind.tactile, ContextKind.no_position):
            info = self.rep.infer(exploration, eps=eps, need="embedding")
            return info["embedding"], {}
        info = self.rep.infer(exploration, eps=eps, need="pred")
        vec = onehot(info["pred"]) if self.kind is ContextKind.onehot else self._text(info["pred"])
        return vec, {"pred": info["pred"]}


def make_provider(kind: ContextKind, rep: str | Path | None, *, anchors: dict[str, np.ndarray] | None = None) -> ContextProvider:
    """Build the provider for ``kind``.

    ``none`` and ``oracle`` need no representation run; ``tactile``, ``no-position``, ``text``
    and ``onehot`` need ``--rep`` (the run that infers the context at rollout; for ``onehot``
    a run with a CE head). ``anchors`` (text/oracle) defaults to :func:`text_anchors`.
    """
    if kind is ContextKind.none:
        return ContextProvider(kind=kind, dim=0)
    run: RepRun | None = None
    if kind is not ContextKind.oracle:
        if rep is None:
            what = "a representation run with a CE head" if kind is ContextKind.onehot else "a representation run"
            raise ModelError(f"--context {kind.value}: needs --rep RUN ({what}, tactilecli train-rep)")
        run = RepRun(rep)
    if kind in (ContextKind.tactile, ContextKind.no_position):
        assert run is not None
        keys, bank = run.embedding_bank()
        return ContextProvider(kind=kind, dim=int(bank.shape[1]), rep=run, bank_keys=keys, bank=bank)
    if kind is ContextKind.onehot:
        return ContextProvider(kind=kind, dim=ONEHOT_DIM, rep=run)
    table = anchors if anchors is not None else text_anchors()
    return ContextProvider(kind=kind, dim=int(table[AXES[0]].shape[1]), rep=run, anchors=table)
