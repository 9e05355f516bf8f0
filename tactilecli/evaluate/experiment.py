"""``run_experiment``: the paper's representation experiments as suites of variants x seeds.

Suites (paper tables ``rep-ablation`` and ``multiseed``, Appendix B ``open-vocabulary``):

- ``full``: the model.
- ``modality``: vibrotactile only, + force, + velocity, all three.
- ``selection``: mean pooling over all EPs, attention over all EPs, 3 random tokens per EP,
  mean pooling per EP, top-K.
- ``ce``: ours against the cross-entropy baseline (same encoder and token learner, four linear
  heads, argmax).
- ``vocab``: one model per seed decoded with the training prompts, the paraphrases and the strict
  subset.

Layout: ``DIR/experiment.json``, ``DIR/table.md``, ``DIR/runs/<variant>/seed<k>/`` (a RUN each).
A suite is resumable: a seed whose run and evaluations exist is read back, not retrained; a
killed run is continued with ``resume``.

``run_suites`` (``tactilecli experiment all``) runs every suite at once and trains each distinct
configuration once (the full model is also the modality suite's "all three", the selection
suite's top-K and the CE suite's "ours"): ``DIR/runs/<suite>-<variant>/seed<k>/`` and one
``DIR/<suite>/experiment.json`` + ``table.md`` per suite, whose ``run`` fields point at the
shared runs. Runs go seed by seed (every configuration's seed 0 first), and the documents are rewritten each
time another seed is whole, so a stopped set has tables of its whole seeds.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.dataset import Dataset, open_dataset
from tactilecli.errors import ConfigError, ModelError
from tactilecli.jsonio import read_json, write_json
from tactilecli.labels import AXES
from tactilecli.progress import ProgressFn
from tactilecli.seeds import check_seeds

__all__ = ["SUITES", "SUITE_ORDER", "Variant", "merge_documents", "merge_experiments", "run_experiment", "run_suites", "summarise",
           "table_markdown"]


@dataclass(frozen=True)
class Variant:
    name: str
    label: str
    overrides: dict[str, Any] = field(default_factory=dict)
    vocab: str | None = None  # vocab suite: decode with this vocabulary instead of evaluate
    train_as: str | None = None  # vocab suite: variants share the run of this name


_POOL = {"model.nograd_unselected": False}
#: the paper's three modalities, named explicitly: the cpu preset defaults to vibrotactile only
_ALL = {"model.modalities": ["vibro", "force", "velocity"]}
#: the paper's token learner, named explicitly: the cpu preset pools each EP's tokens by their mean
_TOPK = {"model.selection": "topk"}

SUITES: dict[str, list[Variant]] = {
    "full": [Variant("full", "Ours (all modalities, top-K)", {**_TOPK, **_ALL})],
    "modality": [
        Variant("vibro", "Vibrotactile only", {**_TOPK, "model.modalities": ["vibro"]}),
        Variant("force", "Force only", {**_TOPK, "model.modalities": ["force"]}),
        Variant("velocity", "Velocity only", {**_TOPK, "model.modalities": ["velocity"]}),
        Variant("vibro_force", "Vibrotactile + force", {**_TOPK, "model.modalities": ["vibro", "force"]}),
        Variant("vibro_velocity", "Vibrotactile + velocity", {**_TOPK, "model.modalities": ["vibro", "velocity"]}),
        Variant("force_velocity", "Force + velocity", {**_TOPK, "model.modalities": ["force", "velocity"]}),
        Variant("all", "Ours (all modalities, top-K)", {**_TOPK, **_ALL}),
    ],
    "selection": [
        Variant("mean_all", "Mean pooling over all EPs", {"model.selection": "mean_all", **_POOL, **_ALL}),
        Variant("attention_all", "Attention over all EPs", {"model.selection": "attention_all", **_POOL, **_ALL}),
        Variant("random_per_ep", "Random 3 tokens per EP", {"model.selection": "random_per_ep", **_POOL, **_ALL}),
        Variant("mean_per_ep", "Mean pooling per EP", {"model.selection": "mean_per_ep", **_POOL, **_ALL}),
        Variant("topk", "Ours (all modalities, top-K)", {**_TOPK, **_ALL}),
        Variant("topk_per_ep", "Top-K, K/6 per EP (departure)", {**_TOPK, "model.ep_quota": True, **_ALL}),
    ],
    "ce": [
        Variant("ours", "Ours", {**_TOPK, **_ALL}),
        Variant("ce", "CE", {"model.head": "ce", **_TOPK, **_ALL}),
    ],
    "vocab": [
        Variant("training", "Training prompts", vocab="training", train_as="model"),
        Variant("paraphrases", "Paraphrases (29)", vocab="paraphrases", train_as="model"),
        Variant("strict", "Strict paraphrases (17)", vocab="strict", train_as="model"),
    ],
}

_EVAL_SPLITS = ("seen", "unseen")
#: ``experiment all``: the suites in the order their first seeds pay off
SUITE_ORDER = ("full", "ce", "selection", "modality", "vocab")


def _one(args: tuple[str, str, str, int, dict[str, Any], list[str], list[str | None], int]) -> tuple[str, int, dict[str, Any]]:
    """Train (or resume / reuse) one seed's run and score it. Runs in a worker process."""
    dataset, run_dir, preset, seed, overrides, splits, vocabs, threads = args
    from tactilecli.evaluate.inference import decode, evaluate
    from tactilecli.train import train_rep

    run = Path(run_dir)
    if threads:
        import torch

        torch.set_num_threads(threads)
        overrides = {**overrides, "training.threads": threads}
    if not (run / "model.safetensors").is_file():
        train_rep(dataset, run, preset=preset, seed=seed, overrides=overrides, resume=(run / "config.json").is_file())
    result: dict[str, Any] = {}
    for vocab in vocabs:
        per_split = {}
        for split in splits:
            if vocab is None:
                f = run / "eval" / f"{split}.json"
                doc = read_json(f, error=ModelError) if f.is_file() else evaluate(run, dataset, split=split)
            else:
                f = run / "decode" / f"{vocab}-{split}.json"
                doc = read_json(f, error=ModelError) if f.is_file() else decode(run, dataset, split=split, vocab=vocab)
            per_split[split] = doc["accuracy"]
        result[str(vocab)] = per_split
    return run_dir, seed, result


def summarise(per_seed: dict[str, dict[str, dict[str, float | None]]]) -> dict[str, dict[str, dict[str, float | None]]]:
    """Mean and sample std (ddof 1; None for one seed) per split and axis; ``mean`` is the average of
    the four axes, its std computed across the per-seed averages (as the paper's tables)."""
    out: dict[str, dict[str, dict[str, float | None]]] = {}
    splits = sorted({s for v in per_seed.values() for s in v})
    for split in splits:
        out[split] = {}
        for key in (*AXES, "mean"):
            vals = [v[split][key] for v in per_seed.values() if split in v and v[split].get(key) is not None]
            if not vals:
                out[split][key] = {"mean": None, "std": None}
                continue
            arr = np.asarray(vals, dtype=np.float64)
            out[split][key] = {"mean": float(arr.mean()), "std": float(arr.std(ddof=1)) if len(arr) > 1 else None}
    return out


def _cell(v: dict[str, float | None]) -> str:
    if v["mean"] is None:
        return "n/a"
    return f"{v['mean']:.2f} ± {v['std']:.2f}" if v["std"] is not None else f"{v['mean']:.2f}"


def table_markdown(doc: dict[str, Any]) -> str:
    """The layout of the paper's ``rep-ablation`` / ``multiseed`` tables: one row per variant and
    split (S = seen, U = unseen), columns Content, Fill Level, Material, Rigidity, Avg."""
    seeds = doc["seeds"]
    lines = [
        f"# Experiment `{doc['suite']}`",
        "",
        f"Mean ± sample standard deviation over {len(seeds)} seed(s) ({', '.join(map(str, seeds))}); "
        "Avg. is the mean over the four axes, its std across the per-seed averages. "
        f"Preset `{doc['preset']}`, dataset `{doc['dataset']}`.",
        "",
        "| Method (split) | Content | Fill Level | Material | Rigidity | Avg. |",
        "|---|---|---|---|---|---|",
    ]
    for v in doc["variants"]:
        for split, tag in (("seen", "S"), ("unseen", "U")):
            if split not in v["summary"]:
                continue
            s = v["summary"][split]
            lines.append(f"| {v['label']} ({tag}) | " + " | ".join(_cell(s[k]) for k in (*AXES, "mean")) + " |")
    return "\n".join(lines) + "\n"


def _check_args(seeds: Sequence[int], jobs: int) -> list[int]:
    seed_list = check_seeds(seeds)
    if jobs < 1:
        raise ConfigError(f"--jobs {jobs}: expected >= 1")
    return seed_list


def _eval_splits(ds: Dataset) -> list[str]:
    splits = [s for s in _EVAL_SPLITS if s in ds.splits]
    if not splits:
        raise ConfigError(f"{ds.path}: no seen or unseen split to evaluate (splits: {', '.join(ds.splits)})")
    return splits


def _execute(tasks: list[tuple[Any, ...]], jobs: int, runs_root: Path, label: str,
             on_progress: ProgressFn | None,
             on_seed: Callable[[list[int], dict[tuple[str, int], dict[str, Any]]], object] | None = None,
             ) -> dict[tuple[str, int], dict[str, Any]]:
    """Run ``tasks`` (arguments of ``_one``) in order, ``jobs`` at a time; results by (run dir, seed).

    ``on_seed(seeds, results)`` is called each time another seed has all its tasks done, with every
    whole seed so far (sorted), so that a stopped run leaves tables of its whole seeds.
    """
    results: dict[tuple[str, int], dict[str, Any]] = {}
    done = 0
    total = len(tasks)
    pending: dict[int, int] = {}
    for t in tasks:
        pending[t[3]] = pending.get(t[3], 0) + 1
    whole: list[int] = []

    def record(run_dir: str, seed: int, res: dict[str, Any]) -> None:
        results[(run_dir, seed)] = res
        pending[seed] -= 1
        if pending[seed] == 0:
            whole.append(seed)
            if on_seed is not None:
                on_seed(sorted(whole), results)

    if on_progress:
        on_progress(0, total, f"{label}: {total} run(s)")
    if jobs == 1:
        for t in tasks:
            run_dir, seed, res = _one(t)
            record(run_dir, seed, res)
            done += 1
            if on_progress:
                on_progress(done, total, f"{Path(run_dir).parent.name} seed {seed}")
        return results
    from tactilecli.parallel import worker_pool

    try:
        with worker_pool(jobs) as pool:  # on an error or Ctrl-C: cancels the rest, terminates workers
            futures = [pool.submit(_one, t) for t in tasks]
            for fut in as_completed(futures):
                run_dir, seed, res = fut.result()
                record(run_dir, seed, res)
                done += 1
                if on_progress:
                    on_progress(done, total, f"{Path(run_dir).parent.name} seed {seed}")
    except BaseException:  # a worker killed mid-write leaves a <file>.partial-<pid>; its run resumes
        if runs_root.is_dir():
            for p in runs_root.rglob("*.partial*"):
                if p.is_file():
                    p.unlink(missing_ok=True)
        raise
    return results


def _suite_doc(suite: str, variants: list[Variant], run_of: dict[str, Path], out: Path, ds: Dataset,
               seed_list: list[int], splits: list[str], preset: str, overrides: dict[str, Any] | None,
               results: dict[tuple[str, int], dict[str, Any]]) -> dict[str, Any]:
    """Write ``out/experiment.json`` and ``out/table.md`` of one suite; ``run_of[variant]`` is its run folder."""
    doc_variants = []
    for v in variants:
        run = run_of[v.name]
        per_seed = {str(seed): results[(str(run / f"seed{seed}"), seed)][str(v.vocab)] for seed in seed_list}
        doc_variants.append({"name": v.name, "label": v.label, "run": os.path.relpath(run, out), "vocab": v.vocab,
                             "overrides": {**(overrides or {}), **v.overrides},
                             "per_seed": per_seed, "summary": summarise(per_seed)})
    doc = {"kind": "experiment", "suite": suite, "preset": preset, "dataset": str(ds.path), "seeds": seed_list,
           "splits": splits, "variants": doc_variants}
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "experiment.json", doc)
    (out / "table.md").write_text(table_markdown(doc))
    return doc


def run_experiment(
    suite: str,
    dataset: Dataset | str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    seeds: Sequence[int],
    preset: str = "cpu",
    jobs: int = 1,
    on_progress: ProgressFn | None = None,
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train every variant of ``suite`` for every seed, score seen/unseen, write the tables."""
    if suite not in SUITES:
        raise ConfigError(f"experiment {suite!r}: expected one of {', '.join(SUITES)}, all")
    seed_list = _check_args(seeds, jobs)
    ds = dataset if isinstance(dataset, Dataset) else open_dataset(dataset)
    splits = _eval_splits(ds)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    variants = SUITES[suite]
    # jobs (variant-run, seed): variants that share a run (vocab suite) train once
    runs: dict[str, tuple[dict[str, Any], list[str | None]]] = {}
    for v in variants:
        key = v.train_as or v.name
        ov, vocabs = runs.setdefault(key, ({**(overrides or {}), **v.overrides}, []))
        vocabs.append(v.vocab)
    threads = max(1, (os.cpu_count() or 1) // jobs)
    tasks = [
        (str(ds.path), str(out / "runs" / key / f"seed{seed}"), preset, seed, ov, splits, vocabs, threads if jobs > 1 else 0)
        for key, (ov, vocabs) in runs.items() for seed in seed_list
    ]
    run_of = {v.name: out / "runs" / (v.train_as or v.name) for v in variants}

    def write(whole: list[int], results: dict[tuple[str, int], dict[str, Any]]) -> None:
        _suite_doc(suite, variants, run_of, out, ds, whole, splits, preset, overrides, results)

    results = _execute(tasks, jobs, out / "runs", suite, on_progress, on_seed=write)
    return _suite_doc(suite, variants, run_of, out, ds, seed_list, splits, preset, overrides, results)


def run_suites(
    dataset: Dataset | str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    seeds: Sequence[int],
    suites: Sequence[str] = SUITE_ORDER,
    preset: str = "cpu",
    jobs: int = 1,
    on_progress: ProgressFn | None = None,
    overrides: dict[str, Any] | None = None,
) -> dict[str, dict[str, Any]]:
    """Every suite in ``suites``, each distinct configuration trained once per seed; returns the
    suite documents by name (also written to ``out/<suite>/``)."""
    unknown = [s for s in suites if s not in SUITES]
    if unknown:
        raise ConfigError(f"experiment {unknown[0]!r}: expected one of {', '.join(SUITES)}")
    seed_list = _check_args(seeds, jobs)
    ds = dataset if isinstance(dataset, Dataset) else open_dataset(dataset)
    splits = _eval_splits(ds)
    out = Path(out)
    runs_root = out / "runs"
    # one run folder per distinct configuration, named after the first variant that asks for it
    by_config: dict[str, tuple[Path, dict[str, Any], list[str | None]]] = {}
    run_of: dict[tuple[str, str], Path] = {}
    for suite in suites:
        for v in SUITES[suite]:
            ov = {**(overrides or {}), **v.overrides}
            key = json.dumps(ov, sort_keys=True)
            name = f"{suite}-{v.train_as or v.name}"
            run_dir, _, vocabs = by_config.setdefault(key, (runs_root / name, ov, []))
            if v.vocab not in vocabs:
                vocabs.append(v.vocab)
            run_of[(suite, v.name)] = run_dir
    threads = max(1, (os.cpu_count() or 1) // jobs)
    tasks = [
        (str(ds.path), str(run_dir / f"seed{seed}"), preset, seed, ov, splits, vocabs, threads if jobs > 1 else 0)
        for seed in seed_list for run_dir, ov, vocabs in by_config.values()
    ]
    def write(whole: list[int], results: dict[tuple[str, int], dict[str, Any]]) -> dict[str, dict[str, Any]]:
        docs = {}
        for suite in suites:
            variants = SUITES[suite]
            docs[suite] = _suite_doc(suite, variants, {v.name: run_of[(suite, v.name)] for v in variants},
                                     out / suite, ds, whole, splits, preset, overrides, results)
        return docs

    results = _execute(tasks, jobs, runs_root, "experiment all", on_progress, on_seed=write)
    return write(seed_list, results)


def _suite_docs_of(path: Path) -> dict[str, Path]:
    """The suite documents one merge input holds: ``{suite: experiment.json}``.

    ``path`` is an ``experiment.json``, a suite folder holding one, or a folder of ``experiment all``
    (one ``<suite>/experiment.json`` each).
    """
    if path.is_file():
        files = [path]
    elif (path / "experiment.json").is_file():
        files = [path / "experiment.json"]
    else:
        files = sorted(p / "experiment.json" for p in path.iterdir() if (p / "experiment.json").is_file()) \
            if path.is_dir() else []
    if not files:
        raise ConfigError(f"{path}: no experiment.json here (expected an experiment document, a suite folder "
                          "or a folder of `experiment all`)")
    out: dict[str, Path] = {}
    for f in files:
        doc = read_json(f, error=ConfigError)
        if not isinstance(doc, dict) or doc.get("kind") != "experiment" or "suite" not in doc:
            raise ConfigError(f"{f}: not an experiment document (expected kind 'experiment')")
        if doc["suite"] in out:
            raise ConfigError(f"{f}: a second document of suite {doc['suite']!r} in {path}")
        out[doc["suite"]] = f
    return out


def merge_documents(docs: Sequence[tuple[str, dict[str, Any]]]) -> dict[str, Any]:
    """One suite's documents, each ``(source, doc)``, as one document over the union of their seeds.

    The documents must agree on suite, preset, splits and every variant's name, vocabulary and
    overrides; a seed present in two documents must carry the same figures.
    """
    src0, first = docs[0]
    merged_variants = [{**v, "per_seed": dict(v["per_seed"])} for v in first["variants"]]
    sources = [{"path": src0, "dataset": first.get("dataset"), "seeds": list(first["seeds"])}]
    for src, doc in docs[1:]:
        for key in ("suite", "preset", "splits"):
            if doc.get(key) != first.get(key):
                raise ConfigError(f"{src}: {key} {doc.get(key)!r} differs from {first.get(key)!r} in {src0}")
        names = [(v["name"], v.get("vocab"), v.get("overrides")) for v in doc["variants"]]
        want = [(v["name"], v.get("vocab"), v.get("overrides")) for v in first["variants"]]
        if names != want:
            raise ConfigError(f"{src}: its variants (names, vocabularies, overrides) differ from those of {src0}")
        for mv, v in zip(merged_variants, doc["variants"]):
            for seed, figs in v["per_seed"].items():
                if seed in mv["per_seed"] and mv["per_seed"][seed] != figs:
                    raise ConfigError(f"{src}: seed {seed} of variant {v['name']!r} differs from an earlier input's")
                mv["per_seed"][seed] = figs
        sources.append({"path": src, "dataset": doc.get("dataset"), "seeds": list(doc["seeds"])})
    seeds = sorted({int(s) for v in merged_variants for s in v["per_seed"]})
    for mv in merged_variants:
        mv["per_seed"] = {str(s): mv["per_seed"][str(s)] for s in seeds if str(s) in mv["per_seed"]}
        mv["summary"] = summarise(mv["per_seed"])
    return {**first, "seeds": seeds, "variants": merged_variants, "sources": sources}


def merge_experiments(inputs: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """Merge experiment outputs run apart (other seeds, another session) into ``out``.

    Every input is an ``experiment.json``, a suite folder or an ``experiment all`` folder; the
    suites found in them are merged suite by suite into ``out/<suite>/experiment.json`` and
    ``table.md`` (into ``out`` itself when there is one suite). Returns the documents by suite.
    """
    if len(inputs) < 2:
        raise ConfigError(f"experiment-merge: {len(inputs)} input(s), expected at least two")
    found: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for p in inputs:
        path = Path(p)
        if not path.exists():
            raise ConfigError(f"{path}: no such file or folder")
        for suite, f in _suite_docs_of(path).items():
            found.setdefault(suite, []).append((str(f), read_json(f, error=ConfigError)))
    out = Path(out)
    result = {}
    for suite, docs in found.items():
        if len(docs) < 2:
            raise ConfigError(f"suite {suite!r}: only {docs[0][0]} holds it, nothing to merge it with")
        doc = merge_documents(docs)
        folder = out if len(found) == 1 else out / suite
        folder.mkdir(parents=True, exist_ok=True)
        write_json(folder / "experiment.json", doc)
        (folder / "table.md").write_text(table_markdown(doc))
        result[suite] = doc
    return result
