"""``probe``: what a dataset's fixed features hold, before anything is trained.

Per trial, fixed features are computed from the stored windows (EP windows only, as training
uses them), in EP order (an EP the trial lacks gives a row of zeros after standardisation):

- ``vibro_max``: per EP, per microphone and mel band, the max over windows of the band's max over
  frames (log-mel dB): the transient peaks of taps, squeezes and impacts;
- ``vibro_mean``: per EP, per microphone and mel band, the mean log-mel over windows and frames;
- ``force``: per EP, the mean, standard deviation and mean absolute first difference of each of
  the six normalised wrench channels over the EP's samples;
- ``velocity``: the same three statistics of the three velocity channels;
- ``all``: the four concatenated.

On each feature set two classifiers are fitted per axis on the ``train`` split with
scikit-learn and scored on every other split: a logistic regression on standardised features
(L2, ``C = 0.1``, lbfgs) and a cosine 1-nearest-neighbour on the same standardised features.
The majority class of the training trials is the baseline.

Each (features, classifier) row gives per split the same document as ``evaluate``
(``kind: evaluation``: accuracy, majority baseline, confusion, per-trial predictions), so the
report draws it beside learned runs. The whole result is one ``kind: probe`` document.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.dataset import Dataset, open_dataset
from tactilecli.errors import DatasetError
from tactilecli.labels import AXES, AXIS_CLASSES, EP_ORDER

__all__ = ["CLASSIFIERS", "FEATURE_SETS", "probe", "trial_features"]

#: Feature sets in report order (``all`` last).
FEATURE_SETS = ("vibro_max", "vibro_mean", "force", "velocity", "all")
#: ``logreg``: standardised logistic regression (C = 0.1); ``1nn``: cosine 1-nearest-neighbour.
CLASSIFIERS = ("logreg", "1nn")
#: inverse L2 strength of the logistic regression: strong, since trials are few (tens to a few
#: hundred) against hundreds to thousands of features
_C = 0.1
_N_EP = len(EP_ORDER)


def _series_stats(x: np.ndarray) -> np.ndarray:
    """x (windows, samples, channels) -> (3 * channels,): mean, std and mean |diff| over all samples."""
    flat = x.reshape(-1, x.shape[-1]).astype(np.float64)
    diff = np.abs(np.diff(x.astype(np.float64), axis=1)).reshape(-1, x.shape[-1])
    return np.concatenate([flat.mean(0), flat.std(0), diff.mean(0) if len(diff) else np.zeros(x.shape[-1])])


def trial_features(ds: Dataset, trial_ids: list[str]) -> dict[str, np.ndarray]:
    """Fixed per-trial features ``{set: (n_trials, n_features)}`` (float64), see the module docstring."""
    from tactilecli.features.normalizer import Normalizer
    from tactilecli.train.data import build_index

    index = build_index(ds, trial_ids)
    norm = Normalizer.from_stats(ds.stats, where=str(ds.path / "stats.json"))
    n_mics, n_mels = int(ds.mel.shape[1]), int(ds.mel.shape[2])
    shapes = {"vibro_max": (n_mics, n_mels), "vibro_mean": (n_mics, n_mels), "force": (18,), "velocity": (9,)}
    out = {k: np.zeros((len(index), _N_EP, int(np.prod(s))), dtype=np.float64) for k, s in shapes.items()}
    for i, (rows, eps) in enumerate(zip(index.rows, index.ep)):
        lo, hi = int(rows.min()), int(rows.max()) + 1  # a trial's rows are one contiguous run
        mel = np.asarray(ds.mel[lo:hi], dtype=np.float32)[rows - lo]
        wrench = norm.standardize("wrench", np.asarray(ds.wrench[lo:hi], dtype=np.float32)[rows - lo])
        vel = norm.standardize("velocity", np.asarray(ds.velocity[lo:hi], dtype=np.float32)[rows - lo])
        band_max = mel.max(axis=3)  # (w, mics, mels)
        band_mean = mel.mean(axis=3)
        for e in range(_N_EP):
            sel = eps == e
            if not sel.any():
                continue
            out["vibro_max"][i, e] = band_max[sel].max(axis=0).ravel()
            out["vibro_mean"][i, e] = band_mean[sel].mean(axis=0).ravel()
            out["force"][i, e] = _series_stats(wrench[sel])
            out["velocity"][i, e] = _series_stats(vel[sel])
    feats = {k: v.reshape(len(index), -1) for k, v in out.items()}
    feats["all"] = np.concatenate([feats[k] for k in shapes], axis=1)
    return feats


def _labels(ds: Dataset, trial_ids: list[str]) -> np.ndarray:
    from tactilecli.train.data import build_index

    return build_index(ds, trial_ids, include_transit=True).labels


def _fit_predict(kind: str, x_tr: np.ndarray, y_tr: np.ndarray, tests: list[np.ndarray]) -> list[np.ndarray]:
    """Fit one classifier on (x_tr, y_tr) and predict each array of ``tests``."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.preprocessing import StandardScaler

    classes = np.unique(y_tr)
    if len(classes) == 1:  # one class in training: every prediction is that class
        return [np.full(len(x), classes[0], dtype=np.int64) for x in tests]
    scaler = StandardScaler().fit(x_tr)
    a = scaler.transform(x_tr)
    clf: Any
    if kind == "1nn":
        clf = KNeighborsClassifier(n_neighbors=1, metric="cosine", algorithm="brute")
    else:
        clf = LogisticRegression(C=_C, max_iter=5000)
    clf.fit(a, y_tr)
    return [clf.predict(scaler.transform(x)).astype(np.int64) for x in tests]


def _evaluation(split: str, ids: list[str], y: np.ndarray, pred: dict[str, np.ndarray],
                majority: dict[str, int]) -> dict[str, Any]:
    acc = {a: float((pred[a] == y[:, i]).mean()) for i, a in enumerate(AXES)}
    acc["mean"] = float(np.mean([acc[a] for a in AXES]))
    base = {a: float((y[:, i] == majority[a]).mean()) for i, a in enumerate(AXES)}
    base["mean"] = float(np.mean([base[a] for a in AXES]))
    confusion = {}
    for i, a in enumerate(AXES):
        m = np.zeros((len(AXIS_CLASSES[a]),) * 2, dtype=np.int64)
        np.add.at(m, (y[:, i], pred[a]), 1)
        confusion[a] = {"labels": list(AXIS_CLASSES[a]), "matrix": m.tolist()}
    return {
        "kind": "evaluation",
        "split": split,
        "n_trials": len(ids),
        "accuracy": acc,
        "majority_baseline": base,
        "confusion": confusion,
        "trials": [{"trial_id": t, **{a: {"true": AXIS_CLASSES[a][int(y[j, i])], "pred": AXIS_CLASSES[a][int(pred[a][j])]}
                                      for i, a in enumerate(AXES)}} for j, t in enumerate(ids)],
    }


def probe(dataset: Dataset | str | os.PathLike[str], *, out: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Fit the fixed-feature baselines on ``train`` and score every other split.

    Returns the ``kind: probe`` document; with ``out`` it is also written to ``OUT/probe.json``
    (atomically), and each row's evaluations to ``OUT/<features>-<classifier>/eval/<split>.json``
    so that ``report OUT/<row>`` reads a row as a run.
    """
    ds = dataset if isinstance(dataset, Dataset) else open_dataset(dataset)
    if "train" not in ds.splits:
        raise DatasetError(f"{ds.path}: no 'train' split to fit the probes on (splits: {', '.join(ds.splits) or 'none'})")
    tests = [s for s in ds.splits if s != "train"]
    if not tests:
        raise DatasetError(f"{ds.path}: only a 'train' split; the probes need another split to score (e.g. seen, unseen)")
    train_ids = ds.split("train")
    if len(train_ids) < 2:
        raise DatasetError(f"{ds.path}: {len(train_ids)} training trial(s); the probes need at least 2")
    y_tr = _labels(ds, train_ids)
    f_tr = trial_features(ds, train_ids)
    majority = {a: int(np.bincount(y_tr[:, i], minlength=len(AXIS_CLASSES[a])).argmax()) for i, a in enumerate(AXES)}
    per_split = {s: (ds.split(s), _labels(ds, ds.split(s)), trial_features(ds, ds.split(s))) for s in tests}

    rows: list[dict[str, Any]] = []
    for fs in FEATURE_SETS:
        for clf in CLASSIFIERS:
            row: dict[str, Any] = {"name": f"{fs}-{clf}", "features": fs, "classifier": clf, "splits": {}}
            preds = {a: _fit_predict(clf, f_tr[fs], y_tr[:, i], [f[fs] for _, _, f in per_split.values()])
                     for i, a in enumerate(AXES)}
            for j, (s, (ids, y, _)) in enumerate(per_split.items()):
                row["splits"][s] = _evaluation(s, ids, y, {a: preds[a][j] for a in AXES}, majority)
            rows.append(row)
    majority_row = {s: _evaluation(s, ids, y, {a: np.full(len(ids), majority[a]) for a in AXES}, majority)
                    for s, (ids, y, _) in per_split.items()}
    doc: dict[str, Any] = {
        "kind": "probe",
        "dataset": str(ds.path),
        "n_train": len(train_ids),
        "splits": {s: len(v[0]) for s, v in per_split.items()},
        "classifiers": {"logreg": f"StandardScaler + LogisticRegression(C={_C}, lbfgs)",
                        "1nn": "StandardScaler + 1-nearest-neighbour, cosine distance"},
        "n_features": {fs: int(f_tr[fs].shape[1]) for fs in FEATURE_SETS},
        "rows": rows,
        "majority": majority_row,
    }
    if out is not None:
        from tactilecli.jsonio import write_json

        root = Path(out)
        if root.exists() and not root.is_dir():
            raise DatasetError(f"--out {root}: exists and is not a folder")
        for row in rows:
            for s, ev in row["splits"].items():
                write_json(root / row["name"] / "eval" / f"{s}.json", {**ev, "method": f"probe {row['name']}"})
        write_json(root / "probe.json", doc)
    return doc
