"""``evaluate``, ``decode`` (with streaming and EP subsets) and ``embed`` over a finished run.

Files (docs/architecture.md, "Representation run"):
``RUN/eval/<split>.json``, ``RUN/decode/<vocab>-<split>.json``, ``RUN/stream/<split>.json``,
``RUN/embed/<split>.parquet``. With ``eps`` the decode file is ``<vocab>-<split>-<ep>+<ep>.json``.

Decoding semantics: ``evaluate`` scores against the training anchors exactly as trained (one
anchor per class, the mean of its prompts' embeddings). ``decode`` scores every prompt of the
vocabulary separately; a class's score is its best prompt's cosine, the winner's ``margin`` is its
cosine minus the best cosine of any other class on that axis. A vocabulary that has no prompt for a
trial's true class (``strict`` has none for solid content, full, glass) cannot be right or wrong
on that trial: accuracy is computed over the covered trials and ``coverage`` says how many.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tactilecli.dataset import Dataset, open_dataset
from tactilecli.errors import ConfigError, DatasetError, ModelError
from tactilecli.jsonio import atomic_path, write_json
from tactilecli.labels import AXES, AXIS_CLASSES, EP_ORDER
from tactilecli.text import Vocabulary, embed_texts, resolve_vocab
from tactilecli.train.checkpoint import LoadedRun, load_run
from tactilecli.train.data import TrialIndex, build_index
from tactilecli.train.predict import Predictions, accuracy, classify, predict, predict_prefixes

__all__ = ["decode", "embed", "evaluate"]


def _open(run: LoadedRun | str | os.PathLike[str], dataset: Dataset | str | os.PathLike[str]) -> tuple[LoadedRun, Dataset]:
    lr = run if isinstance(run, LoadedRun) else load_run(run)
    ds = dataset if isinstance(dataset, Dataset) else open_dataset(dataset)
    if ds.n_mics != lr.model.config.n_mics:
        raise DatasetError(f"{ds.path}: {ds.n_mics} microphone(s) but run {lr.path} was trained on {lr.model.config.n_mics}")
    return lr, ds


def _index(lr: LoadedRun, ds: Dataset, split: str) -> TrialIndex:
    ids = ds.split(split)
    if not ids:
        raise DatasetError(f"{ds.path}: split {split!r} has no trials")
    return build_index(ds, ids, include_transit=bool(lr.config["training"].get("include_transit", False)))


def _ep_indices(eps: list[str] | None) -> list[int] | None:
    if eps is None:
        return None
    names = [e.value for e in EP_ORDER]
    bad = [e for e in eps if e not in names]
    if bad or not eps:
        raise ConfigError(f"--eps {','.join(eps)!r}: expected a non-empty list of {', '.join(names)}")
    return [names.index(e) for e in eps]


def _ep_mask_fn(ep_idx: list[int] | None):  # noqa: ANN202 - small closure
    if ep_idx is None:
        return None
    allowed = torch.as_tensor(ep_idx, dtype=torch.long)

    def fn(batch: dict[str, torch.Tensor], valid: torch.Tensor) -> torch.Tensor:
        n_mod = valid.shape[1] // batch["ep"].shape[1]
        return torch.isin(batch["ep"].repeat(1, n_mod), allowed)

    return fn


def _eval_opts(lr: LoadedRun) -> dict[str, Any]:
    t = lr.config["training"]
    return {"eval_batch": int(t.get("eval_batch", 8)), "chunk": int(t.get("chunk", 512))}


def evaluate(run: LoadedRun | str | os.PathLike[str], dataset: Dataset | str | os.PathLike[str], *, split: str) -> dict[str, Any]:
    """Per-axis accuracy, majority baseline and confusion matrices on one split; writes
    ``RUN/eval/<split>.json`` and returns it."""
    lr, ds = _open(run, dataset)
    index = _index(lr, ds, split)
    pred = predict(lr.model, index, lr.norm, seed=int(lr.config.get("seed", 0)), **_eval_opts(lr))
    predicted = classify(lr.model, pred, lr.anchors)
    acc = accuracy(index.labels, predicted)
    # majority class of the run's training trials, scored on this split
    train_lab = build_index(ds, lr.config["data"]["train_trials"], include_transit=True).labels \
        if set(lr.config["data"]["train_trials"]) <= set(ds.trials["trial_id"]) else None
    majority: dict[str, Any] = {}
    for i, a in enumerate(AXES):
        if train_lab is not None:
            cls = int(np.bincount(train_lab[:, i], minlength=len(AXIS_CLASSES[a])).argmax())
        else:  # a different store: the split's own majority (an upper bound of the baseline)
            cls = int(np.bincount(index.labels[:, i], minlength=len(AXIS_CLASSES[a])).argmax())
        majority[a] = float((index.labels[:, i] == cls).mean())
    majority["mean"] = float(np.mean([majority[a] for a in AXES]))
    confusion = {}
    for i, a in enumerate(AXES):
        c = len(AXIS_CLASSES[a])
        m = np.zeros((c, c), dtype=np.int64)
        np.add.at(m, (index.labels[:, i], predicted[a]), 1)
        confusion[a] = {"labels": list(AXIS_CLASSES[a]), "matrix": m.tolist()}
    doc = {
        "kind": "evaluation",
        "split": split,
        "n_trials": len(index),
        "accuracy": acc,
        "majority_baseline": majority,
        "confusion": confusion,
        "trials": [
            {"trial_id": tid, **{a: {"true": AXIS_CLASSES[a][int(index.labels[j, i])],
                                     "pred": AXIS_CLASSES[a][int(predicted[a][j])]} for i, a in enumerate(AXES)}}
            for j, tid in enumerate(index.trial_ids)
        ],
    }
    write_json(lr.path / "eval" / f"{split}.json", doc)
    return doc


def _vocab_anchors(lr: LoadedRun, vocab: Vocabulary) -> dict[str, tuple[list[str], list[str], np.ndarray]]:
    """Per axis: (classes, prompts, unit prompt vectors (n_p, d_obj) in the object space)."""
    out = {}
    for a in AXES:
        pairs = vocab.axis_prompts(a)
        if not pairs:
            raise ConfigError(f"vocabulary {vocab.name!r}: no prompt for axis {a!r}")
        text = torch.from_numpy(embed_texts([p for _, p in pairs]))
        out[a] = ([c for c, _ in pairs], [p for _, p in pairs], lr.model.anchor_space(text).numpy())
    return out


def _decode_preds(pred: Predictions, index: TrialIndex,
                  cand: dict[str, tuple[list[str], list[str], np.ndarray]] | None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    trials: list[dict[str, Any]] = [{"trial_id": t} for t in index.trial_ids]
    acc: dict[str, Any] = {}
    coverage: dict[str, int] = {}
    for i, a in enumerate(AXES):
        true = index.labels[:, i]
        if cand is None:  # CE head: argmax of the axis head
            assert pred.logits is not None
            logits = pred.logits[a]
            p = np.exp(logits - logits.max(1, keepdims=True))
            p /= p.sum(1, keepdims=True)
            win = p.argmax(1)
            srt = np.sort(p, 1)
            margins = srt[:, -1] - srt[:, -2]
            win_cls = [AXIS_CLASSES[a][k] for k in win]
            prompts: list[str | None] = [None] * len(win)
            covered = np.ones(len(true), dtype=bool)
        else:
            classes, plist, vecs = cand[a]
            cos = pred.embedding @ vecs.T  # (n, n_p)
            best = cos.argmax(1)
            cls_arr = np.asarray(classes)
            win_cls = [classes[k] for k in best]
            prompts = [plist[k] for k in best]
            other = np.where(cls_arr[None, :] == np.asarray(win_cls)[:, None], -np.inf, cos)
            second = other.max(1)
            margins = cos[np.arange(len(best)), best] - np.where(np.isfinite(second), second, np.nan)
            covered = np.isin(np.asarray(AXIS_CLASSES[a])[true], cls_arr)
        correct = np.asarray([w == AXIS_CLASSES[a][t] for w, t in zip(win_cls, true)])
        acc[a] = float(correct[covered].mean()) if covered.any() else None
        coverage[a] = int(covered.sum())
        for j in range(len(true)):
            trials[j][a] = {"true": AXIS_CLASSES[a][int(true[j])], "pred": win_cls[j], "prompt": prompts[j],
                            "margin": None if not np.isfinite(margins[j]) else round(float(margins[j]), 6)}
    vals = [acc[a] for a in AXES if acc[a] is not None]
    acc["mean"] = float(np.mean(vals)) if vals else None
    return trials, {"accuracy": acc, "coverage": coverage}


def decode(
    run: LoadedRun | str | os.PathLike[str],
    dataset: Dataset | str | os.PathLike[str],
    *,
    split: str,
    vocab: str | os.PathLike[str] = "training",
    stream: bool = False,
    every_s: float = 15.0,
    eps: list[str] | None = None,
) -> dict[str, Any]:
    """Decode properties per trial with a vocabulary (``training``, ``paraphrases``, ``strict`` or a
    YAML file); ``eps`` restricts the candidate tokens to those EPs (no retraining); ``stream``
    replays each trial with a causal top-K buffer decoded every ``every_s`` seconds and at the end
    and writes ``RUN/stream/<split>.json`` instead."""
    lr, ds = _open(run, dataset)
    voc = resolve_vocab(vocab)
    ep_idx = _ep_indices(eps)
    if lr.model.config.head == "ce" and voc.name != "training":
        raise ModelError(f"{lr.path}: a CE-head run decodes by argmax only; --vocab {voc.name!r} needs a text-aligned run")
    cand = None if lr.model.config.head == "ce" else _vocab_anchors(lr, voc)
    index = _index(lr, ds, split)
    if stream:
        if not every_s > 0:
            raise ConfigError(f"--every {every_s}: expected a positive number of seconds")
        return _stream(lr, index, voc, cand, split, every_s, ep_idx)
    pred = predict(lr.model, index, lr.norm, mask_fn=_ep_mask_fn(ep_idx), seed=int(lr.config.get("seed", 0)),
                   **_eval_opts(lr))
    trials, summary = _decode_preds(pred, index, cand)
    doc = {"kind": "decode", "vocab": voc.name, "split": split, "eps": eps, "n_trials": len(index),
           **summary, "trials": trials}
    suffix = f"-{'+'.join(eps)}" if eps else ""
    write_json(lr.path / "decode" / f"{voc.name}-{split}{suffix}.json", doc)
    return doc


def _stream(lr: LoadedRun, index: TrialIndex, voc: Vocabulary, cand: Any, split: str, every_s: float,
            ep_idx: list[int] | None) -> dict[str, Any]:
    last_end = np.array([e.max() for e in index.end_s])
    horizon = float(last_end.max())
    times = list(np.arange(every_s, horizon, every_s)) + [horizon]
    preds = predict_prefixes(lr.model, index, lr.norm, times, ep_mask=ep_idx, **_eval_opts(lr))
    mean_full = float(last_end.mean())
    points = []
    for t, pred in zip(times, preds):
        _, summary = _decode_preds(pred, index, cand)
        elapsed = float(np.minimum(t, last_end).mean())
        points.append({"t_s": round(float(t), 3), "fraction": round(elapsed / mean_full, 6), **summary})
    doc = {"kind": "stream", "split": split, "vocab": voc.name, "every_s": every_s, "eps": None if ep_idx is None
           else [EP_ORDER[i].value for i in ep_idx], "n_trials": len(index), "mean_duration_s": mean_full,
           "points": points}
    write_json(lr.path / "stream" / f"{split}.json", doc)
    return doc


def embed(run: LoadedRun | str | os.PathLike[str], dataset: Dataset | str | os.PathLike[str], *, split: str,
          out: str | os.PathLike[str] | None = None) -> Path:
    """Object embeddings, labels and the selected tokens of every trial of ``split`` as Parquet
    (default ``RUN/embed/<split>.parquet``). ``selected`` is a list of {rank, window_index,
    start_s, end_s, modality, ep, score} in decreasing score (empty for pooling baselines)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    lr, ds = _open(run, dataset)
    index = _index(lr, ds, split)
    pred = predict(lr.model, index, lr.norm, seed=int(lr.config.get("seed", 0)), **_eval_opts(lr))
    path = Path(out) if out is not None else lr.path / "embed" / f"{split}.parquet"
    if path.suffix != ".parquet":
        raise ConfigError(f"--out {path}: expected a .parquet file name")
    win = ds.windows
    mods = list(lr.model.config.modalities)
    ep_names = [e.value for e in EP_ORDER]
    selected = []
    for j in range(len(index)):
        toks = []
        if pred.idx is not None:
            assert pred.ok is not None and pred.scores is not None  # set with idx (top-K)
            t = int(pred.n_windows[j])
            for r, (p, ok, sc) in enumerate(zip(pred.idx[j], pred.ok[j], pred.scores[j])):
                if not ok:
                    continue
                row = int(index.rows[j][int(p) % t])
                e = int(index.ep[j][int(p) % t])
                toks.append({"rank": r, "window_index": int(win["window_index"].iat[row]),
                             "start_s": float(win["start_s"].iat[row]), "end_s": float(win["end_s"].iat[row]),
                             "modality": mods[int(p) // t], "ep": ep_names[e] if e >= 0 else "transit",
                             "score": float(sc)})
        selected.append(toks)
    table = pa.table({
        "trial_id": pa.array(index.trial_ids, pa.string()),
        "split": pa.array([split] * len(index), pa.string()),
        **{a: pa.array([AXIS_CLASSES[a][int(k)] for k in index.labels[:, i]], pa.string()) for i, a in enumerate(AXES)},
        "embedding": pa.array([row.astype(np.float32) for row in pred.embedding], pa.list_(pa.float32())),
        "selected": pa.array(selected, pa.list_(pa.struct([
            ("rank", pa.int32()), ("window_index", pa.int64()), ("start_s", pa.float64()), ("end_s", pa.float64()),
            ("modality", pa.string()), ("ep", pa.string()), ("score", pa.float32())]))),
    })
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path
