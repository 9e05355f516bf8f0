"""``tactilecli train-rep | evaluate | decode | embed | experiment``: the representation commands."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from tactilecli.cli._common import choice_enum, cli_command, console, emit_json, lazy_progress, progress_bar
from tactilecli.config import parse_sets
from tactilecli.errors import ConfigError
from tactilecli.seeds import SEEDS_HELP, parse_seeds
from tactilecli.train.config import PRESETS

__all__ = ["register"]


#: The training presets (tactilecli.train.config.PRESETS) as a choice, as train-policy's.
Preset: Any = choice_enum("Preset", PRESETS)


PRESET_HELP = ("cpu: the small benchmark on a CPU; paper: the paper's model (GPU); tiny: a smoke test that "
               "trains in seconds and learns nothing useful.")


class Split(str, Enum):
    seen = "seen"
    unseen = "unseen"
    train = "train"


class Suite(str, Enum):
    full = "full"
    modality = "modality"
    selection = "selection"
    ce = "ce"
    vocab = "vocab"
    all = "all"


#: A ProgressFn drawn as a Rich bar, opened at the first report (so its total is known).
_bar = lazy_progress


def _open_inputs(run: Path, dataset: Path, split: str) -> tuple[Any, Any]:
    """Load the run and the dataset and check the split before any bar is drawn: a bad input is one line."""
    from tactilecli.dataset import open_dataset
    from tactilecli.errors import DatasetError
    from tactilecli.train.checkpoint import load_run

    lr, ds = load_run(run), open_dataset(dataset)
    if not ds.split(split):
        raise DatasetError(f"{ds.path}: split {split!r} has no trials")
    return lr, ds


def _acc_line(acc: dict[str, Any]) -> str:
    return "  ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} n/a" for k, v in acc.items())


DatasetArg = Annotated[Path, typer.Argument(metavar="DATASET", help="Dataset folder written by `tactilecli ingest`.",
                                            show_default=False)]
RunArg = Annotated[Path, typer.Argument(metavar="RUN", help="Run folder written by `tactilecli train-rep`.",
                                        show_default=False)]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the result as one JSON document on stdout.")]


@cli_command
def train_rep_cmd(
    dataset: DatasetArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="Run folder (config.json, model.safetensors, metrics.json).")],
    preset: Annotated[Preset, typer.Option("--preset", help=PRESET_HELP)] = Preset.cpu,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the split, initialisation and augmentation.")] = 0,
    epochs: Annotated[int | None, typer.Option("--epochs", min=1, help="Override the preset's epochs.")] = None,
    batch_size: Annotated[int | None, typer.Option("--batch-size", min=2, help="Trials per batch (override).")] = None,
    lr: Annotated[float | None, typer.Option("--lr", min=0.0, help="Adam learning rate (override).")] = None,
    modalities: Annotated[str | None, typer.Option("--modalities", help="Comma list of vibro,force,velocity.")] = None,
    selection: Annotated[str | None, typer.Option("--selection", help="topk | mean_all | attention_all | random_per_ep | mean_per_ep. "
                                                  "Anything but topk also turns the preset's model.nograd_unselected off "
                                                  "(no window is left unselected).")] = None,
    head: Annotated[str | None, typer.Option("--head", help="triplet (text-aligned) | ce (cross-entropy baseline).")] = None,
    threads: Annotated[int | None, typer.Option("--threads", min=1, help="torch threads (default: the cores).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted run in --out.")] = False,
    settings: Annotated[list[str] | None, typer.Option(
        "--set", metavar="SECTION.FIELD=VALUE",
        help="Any model or training field, repeatable: model.k=9, model.ep_quota=true, training.weight_decay=1e-4, "
             "model.modalities=vibro,force (a bare name is a training field: epochs=5; the value is read as JSON, "
             "else as text, then as the field's type; fields: docs/representation.md).")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Train the token-learner model on the dataset's train split (80/20 stratified validation)."""
    from tactilecli.train import train_rep

    overrides: dict[str, Any] = parse_sets(settings or [])
    for key, value in (("training.epochs", epochs), ("training.batch_size", batch_size), ("training.lr", lr),
                       ("training.threads", threads),
                       ("model.selection", selection), ("model.head", head)):
        if value is not None:
            overrides[key] = value
    if modalities is not None:
        overrides["model.modalities"] = [m.strip() for m in modalities.split(",") if m.strip()]
    with lazy_progress("train-rep", json_out) as cb:
        result = train_rep(dataset, out, preset=preset.value, seed=seed, overrides=overrides, resume=resume, on_progress=cb)
    last = result["epochs"][-1] if result["epochs"] else None
    if json_out:
        emit_json({"run": result["run"], "epochs": len(result["epochs"]), "last": last})
        return
    if last is not None:
        console.print(f"epoch {last['epoch']}: loss {last['loss']:.4f}  val {_acc_line(last['val_accuracy'])}",
                      soft_wrap=True)  # one record per line: never wrapped mid-field
    console.print(f"run: [bold]{escape(str(result['run']))}[/]", soft_wrap=True)


@cli_command
def evaluate_cmd(
    run: RunArg,
    dataset: DatasetArg,
    split: Annotated[Split, typer.Option("--split", help="Which trials to score.")] = Split.seen,
    json_out: JsonOpt = False,
) -> None:
    """Per-axis accuracy, majority baseline and confusion matrices (writes RUN/eval/<split>.json)."""
    from tactilecli.evaluate import evaluate

    lr, ds = _open_inputs(run, dataset, split.value)
    with progress_bar("evaluate", 1, disable=json_out) as advance:
        doc = evaluate(lr, ds, split=split.value)
        advance(1)
    if json_out:
        emit_json({k: v for k, v in doc.items() if k != "trials"})
        return
    console.print(f"{split.value}: {doc['n_trials']} trials")
    console.print(f"accuracy  {_acc_line(doc['accuracy'])}", soft_wrap=True)
    console.print(f"majority  {_acc_line(doc['majority_baseline'])}", soft_wrap=True)


@cli_command
def decode_cmd(
    run: RunArg,
    dataset: DatasetArg,
    split: Annotated[Split, typer.Option("--split", help="Which trials to decode.")] = Split.seen,
    vocab: Annotated[str, typer.Option("--vocab", help="training | paraphrases | strict | a YAML vocabulary FILE.")] = "training",
    stream: Annotated[bool, typer.Option("--stream", help="Causal top-K buffer decoded every --every seconds and at the end.")] = False,
    every: Annotated[float, typer.Option("--every", help="Streaming decode interval in seconds.")] = 15.0,
    eps: Annotated[str | None, typer.Option("--eps", help="Decode from these EPs only (comma list), no retraining.")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Decode each trial's properties with a vocabulary's prompts; accuracy per axis.

    The terminal shows the accuracy and the first 10 trials, one per line, the predicted class per
    axis with !true after a wrong one: liquid!empty was decoded liquid, the trial is empty. The
    winning prompt and its cosine margin per axis are in --json and RUN/decode/<vocab>-<split>.json
    (with --stream: accuracy per time step, RUN/stream/<split>.json).
    """
    from tactilecli.evaluate import decode
    from tactilecli.text import resolve_vocab

    ep_list = [e.strip() for e in eps.split(",") if e.strip()] if eps is not None else None
    if stream and not every > 0:
        raise ConfigError(f"--every {every}: expected a positive number of seconds")
    lr, ds = _open_inputs(run, dataset, split.value)
    resolve_vocab(vocab)  # a bad --vocab is one line before the bar
    with progress_bar("decode", 1, disable=json_out) as advance:
        doc = decode(lr, ds, split=split.value, vocab=vocab, stream=stream, every_s=every, eps=ep_list)
        advance(1)
    if json_out:
        emit_json(doc)
        return
    if stream:
        for p in doc["points"]:
            m = p["accuracy"]["mean"]
            console.print(f"t {p['t_s']:7.1f} s  fraction {p['fraction']:.2f}  mean accuracy {m:.3f}" if m is not None
                          else f"t {p['t_s']:7.1f} s  n/a")
        return
    console.print(f"{doc['vocab']} on {split.value}: {doc['n_trials']} trials")
    console.print(f"accuracy  {_acc_line(doc['accuracy'])}", soft_wrap=True)
    axes = ("content", "fill", "material", "rigidity")
    shown = doc["trials"][:10]
    rows = [[t["trial_id"]] + [t[a]["pred"] + ("" if t[a]["pred"] == t[a]["true"] else "!" + t[a]["true"])
                               for a in axes] for t in shown]
    if rows:
        head = ["trial", *axes]
        widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
        for r in [head, *rows]:  # one trial per line, columns padded (80 columns for catalogue ids)
            console.print("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip(), soft_wrap=True,
                          markup=False)
        if any("!" in c for r in rows for c in r[1:]):
            console.print("  predicted!true after a wrong one", markup=False)
    if len(doc["trials"]) > 10:
        console.print(f"  ... {len(doc['trials']) - 10} more (use --json)")


@cli_command
def embed_cmd(
    run: RunArg,
    dataset: DatasetArg,
    split: Annotated[Split, typer.Option("--split", help="Which trials to embed.")] = Split.seen,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Parquet file (default RUN/embed/<split>.parquet).")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Object embeddings, labels and selected tokens (window, modality, EP, score) as Parquet."""
    from tactilecli.evaluate import embed

    if out is not None and out.suffix != ".parquet":
        raise ConfigError(f"--out {out}: expected a .parquet file name")
    lr, ds = _open_inputs(run, dataset, split.value)
    with progress_bar("embed", 1, disable=json_out) as advance:
        path = embed(lr, ds, split=split.value, out=out)
        advance(1)
    if json_out:
        emit_json({"path": str(path)})
        return
    console.print(f"embeddings: [bold]{escape(str(path))}[/]", soft_wrap=True)


@cli_command
def experiment_cmd(
    suite: Annotated[Suite, typer.Argument(metavar="SUITE", help="full | modality | selection | ce | vocab, or all "
                                           "(every suite, each distinct configuration trained once).",
                                           show_default=False)],
    dataset: DatasetArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="Experiment folder (experiment.json, table.md, runs/).")],
    seeds: Annotated[str, typer.Option("--seeds", help=SEEDS_HELP)] = "0-7",
    preset: Annotated[Preset, typer.Option("--preset", help="Training preset of every run. " + PRESET_HELP)] = Preset.cpu,
    epochs: Annotated[int | None, typer.Option("--epochs", min=1, help="Override the preset's epochs.")] = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="Runs trained in parallel (threads split between them).")] = 1,
    settings: Annotated[list[str] | None, typer.Option(
        "--set", metavar="SECTION.FIELD=VALUE",
        help="A model or training field for every run, repeatable (as train-rep --set); a variant's own "
             "settings win.")] = None,
    json_out: JsonOpt = False,
) -> None:
    """One of the paper's experiments over several seeds: per-seed metrics and a mean ± std table."""
    from tactilecli.evaluate import run_experiment, run_suites

    seed_list = parse_seeds(seeds)
    overrides = parse_sets(settings or [])
    if epochs is not None:
        overrides["training.epochs"] = epochs
    with _bar(f"experiment {suite.value}", json_out) as cb:
        if suite is Suite.all:
            docs = run_suites(dataset, out, seeds=seed_list, preset=preset.value, jobs=jobs, on_progress=cb,
                              overrides=overrides or None)
        else:
            docs = {suite.value: run_experiment(suite.value, dataset, out, seeds=seed_list, preset=preset.value, jobs=jobs,
                                                on_progress=cb, overrides=overrides or None)}
    if json_out:
        emit_json(docs if suite is Suite.all else docs[suite.value])
        return
    for name in docs:
        folder = Path(out) / name if suite is Suite.all else Path(out)
        console.print((folder / "table.md").read_text())
    console.print(f"experiment: [bold]{escape(str(out))}[/]", soft_wrap=True)


@cli_command
def experiment_merge_cmd(
    inputs: Annotated[list[Path], typer.Argument(
        metavar="INPUT", help="Experiment outputs to merge: experiment.json files, suite folders or "
                                 "`experiment all` folders (two or more).", show_default=False)],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder of the merged experiment.json and table.md "
                                                          "(one <suite>/ each when there are several suites).")],
    json_out: JsonOpt = False,
) -> None:
    """Merge experiments run apart (other seeds, another session) into one table per suite."""
    from tactilecli.evaluate import merge_experiments

    docs = merge_experiments(inputs, out)
    if json_out:
        emit_json(docs)
        return
    for name in docs:
        folder = Path(out) / name if len(docs) > 1 else Path(out)
        console.print((folder / "table.md").read_text())
    console.print(f"merged: [bold]{escape(str(out))}[/]", soft_wrap=True)


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    app.command("train-rep")(train_rep_cmd)
    app.command("evaluate")(evaluate_cmd)
    app.command("decode")(decode_cmd)
    app.command("embed")(embed_cmd)
    app.command("experiment")(experiment_cmd)
    app.command("experiment-merge")(experiment_merge_cmd)
