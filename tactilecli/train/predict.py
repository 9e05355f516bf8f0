"""Inference over many trials: embeddings, decoded classes, selected tokens, prefix (streaming)
and EP-subset decoding. Everything here runs in eval mode under ``torch.no_grad()``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from tactilecli.features.normalizer import Normalizer
from tactilecli.labels import AXES
from tactilecli.models import TactileRepModel
from tactilecli.train.data import TrialIndex, collate

__all__ = ["Predictions", "accuracy", "classify", "predict", "predict_prefixes"]

#: (batch, tokens valid (B, L)) -> extra candidate mask (B, L)
MaskFn = Callable[[dict[str, torch.Tensor], torch.Tensor], torch.Tensor]


@dataclass
class Predictions:
    """Per-trial outputs, rows in the order of the positions given.

    embedding (n, d_obj) float32 unit rows; logits {axis: (n, C)} for the CE head else None;
    idx/ok (n, K) selected sequence positions and validity (top-K only); scores (n, K) their
    scores; n_windows (n,) the T of each trial (sequence position p is modality p // T, window p % T).
    """

    embedding: np.ndarray
    logits: dict[str, np.ndarray] | None
    idx: np.ndarray | None
    ok: np.ndarray | None
    scores: np.ndarray | None
    n_windows: np.ndarray


def predict(
    model: TactileRepModel,
    index: TrialIndex,
    norm: Normalizer,
    positions: Sequence[int] | None = None,
    *,
    eval_batch: int = 8,
    chunk: int = 512,
    mask_fn: MaskFn | None = None,
    seed: int = 0,
) -> Predictions:
    positions = list(range(len(index))) if positions is None else list(positions)
    was = model.training
    model.eval()
    embs, idxs, oks, scs, lens = [], [], [], [], []
    logits: dict[str, list[np.ndarray]] = {a: [] for a in AXES}
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for s in range(0, len(positions), eval_batch):
            pos = positions[s : s + eval_batch]
            batch = collate(index, pos, norm)
            t = batch["window_valid"].shape[1]
            mask = None
            if mask_fn is not None:
                mask = mask_fn(batch, batch["window_valid"].repeat(1, len(model.config.modalities)))
            out = model(batch, token_mask=mask, generator=g, chunk=chunk)
            embs.append(out.embedding.float().numpy())
            lens.extend([t] * len(pos))
            if out.idx is not None:
                idxs.append(out.idx.numpy())
                oks.append(out.ok.numpy())
                scs.append(out.scores.gather(1, out.idx).float().numpy())
            if out.logits is not None:
                for a in AXES:
                    logits[a].append(out.logits[a].float().numpy())
    model.train(was)
    return Predictions(
        np.concatenate(embs),
        {a: np.concatenate(v) for a, v in logits.items()} if model.config.head == "ce" else None,
        np.concatenate(idxs) if idxs else None,
        np.concatenate(oks) if oks else None,
        np.concatenate(scs) if scs else None,
        np.asarray(lens, dtype=np.int64),
    )


def classify(model: TactileRepModel, pred: Predictions, anchors: dict[str, torch.Tensor]) -> dict[str, np.ndarray]:
    """Predicted class index per axis (n,): cosine to the training anchors, or argmax for CE."""
    out: dict[str, np.ndarray] = {}
    for a in AXES:
        if model.config.head == "ce":
            assert pred.logits is not None
            out[a] = pred.logits[a].argmax(1)
        else:
            out[a] = (pred.embedding @ anchors[a].numpy().T).argmax(1)
    return out


def accuracy(labels: np.ndarray, predicted: dict[str, np.ndarray]) -> dict[str, float]:
    """Per-axis accuracy and their mean; labels (n, 4)."""
    acc = {a: float((predicted[a] == labels[:, i]).mean()) if len(labels) else float("nan") for i, a in enumerate(AXES)}
    acc["mean"] = float(np.mean([acc[a] for a in AXES]))
    return acc


def predict_prefixes(
    model: TactileRepModel,
    index: TrialIndex,
    norm: Normalizer,
    times: Sequence[float],
    *,
    eval_batch: int = 8,
    chunk: int = 512,
    ep_mask: Sequence[int] | None = None,
) -> list[Predictions]:
    """Streaming decode: for every time ``t`` the predictions from the tokens of windows that
    ended by ``t`` (a causal top-K buffer: the K best tokens seen so far). Tokens are encoded once
    per trial; only the pooling is repeated per time. ``ep_mask`` restricts to those EPs."""
    model.eval()
    n_mod = len(model.config.modalities)
    n = len(index)
    embs = [np.zeros((n, model.config.d_obj), dtype=np.float32) for _ in times]
    logits = [{a: np.zeros((n, model.heads[a].out_features), dtype=np.float32) for a in AXES}
              if model.heads is not None else None for _ in times]
    lens = np.zeros(n, dtype=np.int64)
    with torch.no_grad():
        for s in range(0, n, eval_batch):
            pos = list(range(s, min(s + eval_batch, n)))
            batch = collate(index, pos, norm)
            tokens, valid, ep = model.token_grid(batch, chunk=chunk)
            if ep_mask is not None:
                valid = valid & torch.isin(ep, torch.as_tensor(list(ep_mask), dtype=torch.long))
            h = model.fuse(tokens)
            end = batch["end_s"].repeat(1, n_mod)
            lens[pos] = batch["window_valid"].shape[1]
            for ti, t in enumerate(times):
                g = torch.Generator().manual_seed(0)
                feat, *_ = model._pool(h, valid & (end <= t + 1e-9), ep, g)
                emb, lg = model._finish(feat)
                embs[ti][pos] = emb.float().numpy()
                if lg is not None:
                    out_logits = logits[ti]
                    assert out_logits is not None  # heads and their logits come together
                    for a in AXES:
                        out_logits[a][pos] = lg[a].float().numpy()
    return [Predictions(embs[i], logits[i], None, None, None, lens) for i in range(len(times))]
