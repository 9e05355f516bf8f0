"""The report's sections, each built from what the inputs have; an absent input omits its section.

Every builder returns a :class:`Section` or raises :class:`Omitted` with the reason shown on the
page. Figures go to ``DIR/figures/``, tables to ``DIR/tables/`` (Markdown and CSV).
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from tactilecli.labels import AXES
from tactilecli.report import figures as fig
from tactilecli.report._aggregate import (
    COLUMNS,
    Stat,
    group_runs,
    pool_accuracies,
    pool_confusion,
    pool_streams,
    variant_stats,
)
from tactilecli.report._inputs import Inputs, Run
from tactilecli.report.paper_numbers import (
    EXPLORATION_TIME_S,
    MULTISEED,
    PAPER_LABEL,
    POLICY_RESULTS,
    REP_ABLATION,
    VOCAB_ACCURACY,
    PaperAccuracy,
    match_context,
    match_variant,
)
from tactilecli.report.tables import Table, fmt_count, fmt_mean_std, fmt_rate

__all__ = ["SECTIONS", "Omitted", "Section"]

_HEAD = ("Method (split)", "Content", "Fill Level", "Material", "Rigidity", "Avg.")
_SPLIT_TAG = {"seen": "S", "unseen": "U"}


class Omitted(Exception):
    """A section has nothing to show; ``str()`` says which input would give it."""


@dataclass
class Section:
    slug: str
    title: str
    intro: str = ""
    figures: list[tuple[Path, str]] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text.lower()).strip("-") or "x"


def _acc_row(table: Table, label: str, stats: dict[str, tuple[float, float | None, int]]) -> None:
    table.add(label, *(fmt_mean_std(stats[c][0], stats[c][1]) if c in stats else "–" for c in COLUMNS))


#: How a row of ours names the paper's row beside it: ``paper: <name> (real robot)``.
_PAPER_NAMES = {"Ours (all modalities, top-K)": "full model"}
#: The heading words for the paper's own tables ("The paper's numbers (real robot)").
_PAPER_WHERE = "real robot"


def paper_name(label: str, split_tag: str | None = None) -> str:
    """``Ours (all modalities, top-K)`` -> ``paper: full model (real robot)`` (``, S`` with a split)."""
    name = _PAPER_NAMES.get(label, label[:1].lower() + label[1:] if label[1:2].islower() else label)
    return f"paper: {name} ({_PAPER_WHERE}{', ' + split_tag if split_tag else ''})"


def run_name(label: str, runs: list[Run]) -> str:
    """Our runs by their preset: ``cpu preset`` (plus the folder name where it says more than ``run``)."""
    presets = sorted({str(r.config.get("preset")) for r in runs if r.config and r.config.get("preset")})
    if not presets:
        return label
    head = f"{'/'.join(presets)} preset"
    return head if label in ("run", "", ".") else f"{head} ({label})"


def _paper_row(table: Table, ref: PaperAccuracy, split: str) -> None:
    vals = getattr(ref, split)
    table.add(paper_name(ref.label, _SPLIT_TAG[split]), *(fmt_mean_std(*vals[c]) for c in COLUMNS), paper=True)


def _paper_dict(ref: PaperAccuracy | None) -> dict[str, dict[str, tuple[float, float]]] | None:
    return None if ref is None else {"seen": ref.seen, "unseen": ref.unseen}


# -- per-axis accuracy ------------------------------------------------------------------------


def accuracy(inputs: Inputs, out: Path) -> Section:
    sec = Section("accuracy", "Per-axis property accuracy",
                  "Mean over seeds with ±1 sample standard deviation (error bars need two or more seeds). "
                  "Black diamonds and italic rows are the paper's real-robot numbers for the matching variant.")
    for exp in (e for e in inputs.experiments if not e.is_policy):
        variants = [(v.get("label") or v["name"], variant_stats(v)) for v in exp.doc["variants"]]
        refs = [match_variant(v["name"]) or match_variant(v.get("label") or "") for v in exp.doc["variants"]]
        suite = exp.suite
        mirrors = "multiseed" if any(r and r.key == "ce" for r in refs) else "rep-ablation"
        png = fig.accuracy_bars(variants, out / "figures" / f"accuracy-{_slug(suite)}.png",
                                title=f"experiment {suite}: per-axis accuracy", paper=[_paper_dict(r) for r in refs])
        sec.figures.append((png, f"Experiment `{suite}` ({exp.path}): per-axis accuracy per variant, seen and unseen "
                                 f"(the paper's figure 4 a-d layout)."))
        table = Table(f"experiment-{_slug(suite)}", f"Experiment {suite} (layout of the paper's table {mirrors})", _HEAD,
                      note=f"Seeds: {exp.doc.get('seeds', 'n/a')}. Avg. std is across per-seed averages.")
        for (label, stats), ref in zip(variants, refs, strict=True):
            for split in ("seen", "unseen"):
                if split in stats:
                    _acc_row(table, f"{label} ({_SPLIT_TAG[split]})", stats[split])
                    if ref is not None:
                        _paper_row(table, ref, split)
        sec.tables.append(table)
    groups = {k: v for k, v in group_runs(inputs.runs).items() if any(r.evals for r in v)}
    if groups:
        run_variants: list[tuple[str, dict[str, dict[str, Stat]]]] = []
        run_refs: list[dict[str, dict[str, tuple[float, float]]] | None] = []
        table = Table("runs-accuracy", "Runs: per-axis accuracy (RUN/eval)", _HEAD,
                      note="Runs in DIR/<variant>/seed<k>/ folders are pooled as seeds of <variant>. Italic rows: the "
                           "paper's row of the same name, else its full model.")
        for group_label, runs in groups.items():
            label = run_name(group_label, runs)
            by_split: dict[str, dict[str, Stat]] = {}
            ref = match_variant(group_label) or match_variant("ours")
            for split in ("seen", "unseen", *sorted({s for r in runs for s in r.evals} - {"seen", "unseen"})):
                docs = [r.evals[split] for r in runs if split in r.evals]
                if not docs:
                    continue
                pooled = pool_accuracies(docs)
                by_split[split] = pooled
                _acc_row(table, f"{label} ({_SPLIT_TAG.get(split, split)})", pooled)
                base = pool_accuracies(docs, "majority_baseline")
                if base:
                    _acc_row(table, f"  majority baseline ({_SPLIT_TAG.get(split, split)})", base)
                if ref is not None and split in ("seen", "unseen"):
                    _paper_row(table, ref, split)
            run_variants.append((label, by_split))
            run_refs.append(_paper_dict(ref))
        png = fig.accuracy_bars(run_variants, out / "figures" / "accuracy-runs.png", title="runs: per-axis accuracy",
                                paper=run_refs)
        sec.figures.append((png, "Runs: per-axis accuracy, seen and unseen; diamonds: the paper's full model "
                                 "(or the matching ablation row)."))
        sec.tables.append(table)
    if not sec.figures:
        raise Omitted("no representation experiment.json and no RUN/eval/<split>.json among the inputs")
    return sec


def confusion(inputs: Inputs, out: Path) -> Section:
    sec = Section("confusion", "Confusion matrices", "Counts summed over seeds; colour is the row-normalised rate.")
    for label, runs in group_runs(inputs.runs).items():
        for split in sorted({s for r in runs for s in r.evals}):
            mats = pool_confusion([r.evals[split] for r in runs if split in r.evals])
            if not mats:
                continue
            png = fig.confusion_matrices(mats, out / "figures" / f"confusion-{_slug(label)}-{_slug(split)}.png",
                                         title=f"{label}, {split} (n={sum(split in r.evals for r in runs)} runs)")
            sec.figures.append((png, f"{label}: confusion matrices per axis on the {split} split."))
    if not sec.figures:
        raise Omitted("no RUN/eval/<split>.json with a 'confusion' field among the inputs")
    return sec


def training(inputs: Inputs, out: Path) -> Section:
    runs = [(r, r.metrics["epochs"]) for r in inputs.runs if r.metrics and r.metrics["epochs"]]
    if not runs:
        raise Omitted("no RUN/metrics.json with epochs among the inputs")
    sec = Section("training", "Training")
    png = fig.training_curves([(f"{r.label}" + (f" seed{r.seed}" if r.seed is not None else ""), epochs) for r, epochs in runs],
                              out / "figures" / "training.png")
    sec.figures.append((png, "Training loss and validation accuracy (axis average) per epoch."))
    table = Table("training", "Training: last epoch",
                  ("Run", "Model", "Epochs", "Loss", "Val. acc. (avg.)", "Time (s)"))
    for r, epochs in runs:
        last = epochs[-1]
        total = sum(float(e.get("time_s") or 0.0) for e in epochs)
        val = (last.get("val_accuracy") or {}).get("mean")
        table.add(str(r.path.name if r.seed is None else f"{r.label}/seed{r.seed}"), _model_summary(r.config),
                  str(len(epochs)),
                  "–" if last.get("loss") is None else f"{last['loss']:.4f}", fmt_mean_std(val), f"{total:.1f}")
    sec.tables.append(table)
    return sec


def _model_summary(config: dict | None) -> str:
    """``preset; modalities (vibro encoder); selection; head`` from a run's config.json, or "–"."""
    model = (config or {}).get("model")
    if not isinstance(model, dict):
        return "–"
    names = [f"vibro ({model.get('vibro_encoder', 'cnn')})" if m == "vibro" else str(m)
             for m in model.get("modalities") or []]
    selection = model.get("selection")
    if selection == "topk":
        selection = f"topk K={model.get('k')}"
    parts = [(config or {}).get("preset"), " + ".join(names), selection, model.get("head")]
    return "; ".join(str(p) for p in parts if p) or "–"


def _embed_runs(inputs: Inputs) -> list[Run]:
    return [r for r in inputs.all_runs() if r.embeds]


def embedding(inputs: Inputs, out: Path) -> Section:
    from tactilecli.report.embedding import embedding_figure, read_anchors, read_embed_table, text_space_only

    runs = _embed_runs(inputs)
    if not runs:
        raise Omitted("no RUN/embed/<split>.parquet among the inputs")
    run = runs[0]
    anchors = read_anchors(run.anchors) if run.anchors else {}
    if run.anchors and not anchors and text_space_only(run.anchors):
        raise Omitted(f"{run.anchors} holds text-space anchors only (a run from before train-rep stored them in the "
                      "object space as object.<axis>); the report does not rebuild the model's projection: "
                      "train the run again to draw this figure")
    sec = Section("embedding", "Embedding space",
                  f"UMAP of the object embeddings of run {run.path} together with its text anchors (★), one panel per "
                  "axis, coloured by the true label (the paper's embedding figure).")
    if not anchors:
        sec.notes.append("no usable RUN/anchors.safetensors: only object embeddings are drawn")
    for split in sorted(run.embeds, key=lambda s: (s not in ("seen", "unseen"), s)):
        table = read_embed_table(run.embeds[split])
        png, notes = embedding_figure(table, anchors, out / "figures" / f"embedding-{_slug(split)}.png",
                                      title=f"{run.label}, {split} split ({len(table.trial_ids)} trials)")
        sec.figures.append((png, f"Embeddings of the {split} split with text anchors."))
        sec.notes += [f"{split}: {n}" for n in notes]
    return sec


def tokens(inputs: Inputs, out: Path) -> Section:
    from tactilecli.report.embedding import read_embed_table
    from tactilecli.report.tokens import ep_counts, open_dataset_of, parse_tokens, trial_timeline

    sec = Section("tokens", "Token selection",
                  "Which windows the token learner kept: one trial's timeline, and over a split the EPs the "
                  "selected tokens come from (the paper's figure 4 h).")
    counts_by_split: dict[str, Counter[str]] = {}
    timeline_done = False
    for run in _embed_runs(inputs):
        dataset = None
        for split in sorted(run.embeds, key=lambda s: (s not in ("seen", "unseen"), s)):
            table = read_embed_table(run.embeds[split])
            if table.selected is None:
                continue
            if dataset is None:
                dataset = open_dataset_of(run.config, run.path) or False
            per_trial = [parse_tokens(v) for v in table.selected]
            counts_by_split.setdefault(split, Counter()).update(ep_counts(per_trial, table.trial_ids, dataset or None))
            if not timeline_done and per_trial and per_trial[0]:
                segs, streams, picked, note = trial_timeline(table.trial_ids[0], per_trial[0], dataset or None)
                if picked:
                    png = fig.token_timeline(table.trial_ids[0], segs, streams, picked, out / "figures" / "token-timeline.png")
                    sec.figures.append((png, f"Trial {table.trial_ids[0]} ({split} split, run {run.label}): {note}."))
                    timeline_done = True
    for split, counts in counts_by_split.items():
        if sum(counts.values()):
            png = fig.ep_histogram(dict(counts), out / "figures" / f"token-eps-{_slug(split)}.png",
                                   title=f"EPs of the selected tokens, {split} split")
            sec.figures.append((png, f"Share of selected tokens per EP over the {split} split ({sum(counts.values())} tokens)."))
    if not sec.figures:
        pooled = sorted({str((r.config or {}).get("model", {}).get("selection")) for r in _embed_runs(inputs)} - {"topk", "None"})
        if pooled:
            raise Omitted(f"the runs pool tokens without selecting any (model.selection {', '.join(pooled)}); "
                          "a run trained with --selection topk shows the token learner's choices")
        raise Omitted("no selected tokens (column 'selected' of RUN/embed/<split>.parquet, written by "
                      "`tactilecli embed`) among the inputs")
    return sec


def stream(inputs: Inputs, out: Path) -> Section:
    curves: dict[str, list[fig.Curve]] = {}
    table = Table("stream", "Accuracy vs exploration time (axis average)",
                  ("Variant (split)", "Points", "t_s", "fraction", "accuracy (mean ± std)"))
    for label, runs in group_runs(inputs.all_runs()).items():
        for split in sorted({s for r in runs for s in r.streams}):
            c = pool_streams(label, [r.streams[split] for r in runs if split in r.streams])
            if c is None:
                continue
            curves.setdefault(split, []).append(c)
            for i in range(len(c.t_s)):
                table.add(f"{label} ({split})" if i == 0 else "", str(i + 1), f"{c.t_s[i]:.1f}", f"{c.fraction[i]:.2f}",
                          fmt_mean_std(float(c.mean[i]), float(c.std[i]) if c.n_seeds > 1 else None))
    if not curves:
        raise Omitted("no RUN/stream/<split>.json among the inputs")
    sec = Section("stream", "Accuracy vs exploration time",
                  "Streaming decode with a causal top-K token buffer; mean over seeds with a ±1 std band, for "
                  "every variant that has stream results (the model and the CE baseline when both are given). "
                  f"Paper (real robot): full exploration takes {EXPLORATION_TIME_S['all EPs'][0]:.0f} ± "
                  f"{EXPLORATION_TIME_S['all EPs'][1]:.0f} s per object.")
    order = sorted(curves, key=lambda s: (s not in ("seen", "unseen"), s))
    png = fig.stream_curves({s: curves[s] for s in order}, out / "figures" / "stream.png")
    sec.figures.append((png, "Axis-average accuracy against the fraction of the full exploration time."))
    sec.tables.append(table)
    return sec


_VOCAB_ORDER = ("training", "paraphrases", "strict")


def vocab(inputs: Inputs, out: Path) -> Section:
    sec = Section("vocab", "Open-vocabulary decoding",
                  "Axis-average accuracy when decoding with the training prompts, with the paraphrase vocabulary "
                  "and with its strict subset (paraphrases sharing no word stem with a training prompt).")
    table = Table("vocab", "Open-vocabulary decoding (axis average)",
                  ("Run / vocabulary", "Seen", "Unseen", f"Seen, {PAPER_LABEL}", f"Unseen, {PAPER_LABEL}"))
    rows_all = []
    for label, runs in group_runs(inputs.all_runs()).items():
        vocabs = sorted({v for r in runs for v, _ in r.decodes}, key=lambda v: (_VOCAB_ORDER.index(v) if v in _VOCAB_ORDER else 9, v))
        if not vocabs:
            continue
        fallback = "training" not in vocabs and any(r.evals for r in runs)
        if fallback:
            vocabs = ["training", *vocabs]
        rows = []
        for v in vocabs:
            stats = {}
            for split in ("seen", "unseen"):
                if v == "training" and fallback:
                    docs = [r.evals[split] for r in runs if split in r.evals]
                else:
                    docs = [r.decodes[(v, split)] for r in runs if (v, split) in r.decodes]
                pooled = pool_accuracies(docs) if docs else {}
                if "mean" in pooled:
                    stats[split] = pooled["mean"]
            rows.append((v, stats))
            p = VOCAB_ACCURACY.get(v)
            table.add(f"{label} / {v}" + (" (from RUN/eval)" if v == "training" and fallback else ""),
                      *(fmt_mean_std(stats[s][0], stats[s][1]) if s in stats else "–" for s in ("seen", "unseen")),
                      *(f"{x:.2f}" for x in p) if p else ("–", "–"))
        rows_all.append((label, rows))
    for exp in (e for e in inputs.experiments if not e.is_policy):  # the `vocab` suite: one variant per vocabulary, pooled over seeds
        rows = []
        for v in exp.doc["variants"]:
            if not v.get("vocab"):
                continue
            stats = {k: st["mean"] for k, st in variant_stats(v).items() if "mean" in st}
            rows.append((str(v["vocab"]), stats))
            p = VOCAB_ACCURACY.get(str(v["vocab"]))
            table.add(f"experiment {exp.suite} / {v.get('label') or v['vocab']}",
                      *(fmt_mean_std(stats[s][0], stats[s][1]) if s in stats else "–" for s in ("seen", "unseen")),
                      *(f"{x:.2f}" for x in p) if p else ("–", "–"))
        if rows:
            rows_all.append((f"experiment {exp.suite}", rows))
    if not rows_all:
        raise Omitted("no RUN/decode/<vocab>-<split>.json and no `vocab` experiment among the inputs")
    for label, rows in rows_all:
        png = fig.vocab_bars(rows, out / "figures" / f"vocab-{_slug(label)}.png", paper=VOCAB_ACCURACY)
        sec.figures.append((png, f"{label}: accuracy per decoding vocabulary; diamonds: {PAPER_LABEL}."))
    sec.tables.append(table)
    return sec


_POLICY_HEAD = ("Method", "Strategy count", "Strategy rate", "Overall count", "Overall rate")


def _policy_rows(table: Table, label: str, task: str, objects: str, context: str, vibro: bool | None,
                 dec: dict, ov: dict) -> None:
    table.add(label, fmt_count(dec["success"], dec["total"]), fmt_rate(dec["success"], dec["total"]),
              fmt_count(ov["success"], ov["total"]), fmt_rate(ov["success"], ov["total"]))
    ref = match_context(task, objects, context, vibro)
    if ref is not None:
        table.add(paper_name(ref.label), fmt_count(*ref.strategy), fmt_rate(*ref.strategy),
                  fmt_count(*ref.overall), fmt_rate(*ref.overall), paper=True)


_EPISODE_HEAD = ("Run / objects / episode", "Object", "Strategy expected > executed", "Result", "Reason")


def _episode_table(task: str, docs: list[tuple[Run, dict]]) -> Table | None:
    """Every object trial of ``evaluate-policy`` that did not succeed, with the scene's reason."""
    table = Table(f"policy-{_slug(task)}-episodes", f"Policy episodes: {task}, the object trials that failed",
                  _EPISODE_HEAD, note="From RUN/rollouts/<task>-<objects>.json (trials); successes are left out.")
    reasons: Counter[str] = Counter()
    for run, d in docs:
        for t in d.get("trials") or []:
            if t.get("success"):
                continue
            reason = str(t.get("reason") or "–")
            reasons[reason] += 1
            result = "decision ok, task failed" if t.get("decision_success") else "wrong strategy"
            table.add(f"{run.label} / {d['objects']} / {int(t.get('episode', 0)) + 1}", str(t.get("object_id", "?")),
                      f"{t.get('expected_strategy') or '–'} > {t.get('executed_strategy') or '–'}", result, reason)
    if not table.rows:
        return None
    table.note += " Reasons: " + ", ".join(f"{r} ({n})" for r, n in reasons.most_common()) + "."
    return table


def _policy_training(runs: list[Run]) -> Table | None:
    rows = [r for r in runs if r.policy_metrics]
    if not rows:
        return None
    table = Table("policy-training", "Policy training (RUN/metrics.json)",
                  ("Run", "Context", "Preset", "Epochs", "Loss (last epoch)", "Val L1"))
    for r in rows:
        m = r.policy_metrics or {}
        last = (m.get("epochs") or [{}])[-1]
        loss, val = last.get("loss"), last.get("val_l1")
        table.add(r.label, str(m.get("context", "–")), str(m.get("preset", "–")), str(len(m.get("epochs") or [])),
                  "–" if loss is None else f"{loss:.4f}", "–" if val is None else f"{val:.4f}")
    return table


def _settings(doc: dict) -> str:
    """The experiment's ``settings`` (the ``--set`` values that differ from its preset's, written
    by policy-experiment) as ``; train.mel_dropout=0.5``, so that two experiments of one
    configuration but other settings get two rows and are not summed together; "" where none
    differ or the document predates them."""
    out = [f"{k}={json.dumps(v)}" for k, v in sorted((doc.get("settings") or {}).items())]
    return f"; {', '.join(out)}" if out else ""


def _representation(variant: dict) -> str:
    """The representation run a configuration read (recorded by policy-experiment) as
    ``; rep rep0 3fa2c1d0`` (folder name, first 8 hex digits of its weights' SHA-256), so that two
    experiments of one configuration on different representation runs are told apart; "" where
    it read none or the document predates the field."""
    reps = variant.get("representation")
    if not isinstance(reps, (dict, list)) or not reps:
        return ""
    tags = []
    for r in reps if isinstance(reps, list) else [reps]:
        name = Path(str(r.get("run") or "?")).name
        sha = r.get("weights_sha256")
        tags.append(f"{name} {sha[:8]}" if isinstance(sha, str) else name)
    return f"; rep {', '.join(tags)}"


def _policy_all_tasks(exps: list) -> Table | None:
    """Counts of each configuration run on two or more tasks, summed over the tasks of the policy
    experiments (the paper's aggregate, "154/167 seen"), with the paper's sum over the same tasks
    beside where it has the row in every one of them."""
    sums: dict[tuple[str, str], dict] = {}
    for exp in exps:
        task = str(exp.doc["task"])
        for v in exp.doc["variants"]:
            for objects, s in (v.get("summary") or {}).items():
                key = (objects, str(v.get("label") or v["name"]) + _settings(exp.doc))
                row = sums.setdefault(key, {"context": v["context"], "vibro": v.get("vibro"), "tasks": [],
                                            "counts": [0, 0, 0, 0]})
                row["tasks"].append(task)
                c = row["counts"]
                c[0] += s["decision"]["success"]
                c[1] += s["decision"]["total"]
                c[2] += s["overall"]["success"]
                c[3] += s["overall"]["total"]
    if not any(len(set(r["tasks"])) > 1 for r in sums.values()):
        return None  # one task: its own table says it all
    table = Table("policy-all-tasks", "Policy results summed over tasks (the paper's aggregate)", _POLICY_HEAD)
    for objects in sorted({k[0] for k in sums}, key=lambda o: (o != "seen", o)):
        table.heading(f"{objects.capitalize()} objects")
        for (obj, label), row in sums.items():
            tasks = sorted(set(row["tasks"]))
            if obj != objects or len(tasks) < 2:
                continue  # a configuration of one task is in that task's table
            c = row["counts"]
            name, _, settings = label.partition("; ")
            where = ", ".join(tasks) + (f"; {settings}" if settings else "")
            table.add(f"{name} ({where})", fmt_count(c[0], c[1]), fmt_rate(c[0], c[1]),
                      fmt_count(c[2], c[3]), fmt_rate(c[2], c[3]))
            refs = [match_context(t, objects, row["context"], row["vibro"]) for t in tasks]
            if refs and all(r is not None for r in refs):
                ps = [sum(r.strategy[i] for r in refs if r is not None) for i in (0, 1)]
                po = [sum(r.overall[i] for r in refs if r is not None) for i in (0, 1)]
                name = paper_name(next(r for r in refs if r is not None).label)
                table.add(f"{name[:-1]}, {', '.join(tasks)})", fmt_count(*ps), fmt_rate(*ps),
                          fmt_count(*po), fmt_rate(*po), paper=True)
    return table


def policy(inputs: Inputs, out: Path) -> Section:
    docs = [(r, d) for r in inputs.all_runs() for d in r.rollouts]
    exps = [e for e in inputs.experiments if e.is_policy]
    trained = _policy_training(inputs.all_runs())
    if not docs and not exps and trained is None:
        raise Omitted("no RUN/rollouts/<task>-<objects>.json, no policy run and no policy experiment among the inputs")
    sec = Section("policy", "Policy results",
                  "Decision (strategy) and overall task success, seen and unseen objects, in the layout of the "
                  "paper's table policy-results-all; italic rows are the paper's real-robot numbers for the same "
                  "context.")
    if trained is not None:
        sec.tables.append(trained)
    tasks = sorted({d["task"] for _, d in docs} | {e.doc["task"] for e in exps})
    for task in tasks:
        table = Table(f"policy-{_slug(task)}", f"Policy results: {task}", _POLICY_HEAD)
        strat = Table(f"policy-{_slug(task)}-per-strategy", f"Policy results per strategy: {task}",
                      ("Run / context / objects / strategy", "Decision", "Rate", "Overall", "Rate"))
        task_exps = [e for e in exps if e.doc["task"] == task]
        objects_all = {d["objects"] for _, d in docs if d["task"] == task}
        objects_all |= {o for e in task_exps for v in e.doc["variants"] for o in v["summary"]}
        for objects in sorted(objects_all, key=lambda o: (o != "seen", o)):
            table.heading(f"{objects.capitalize()} objects")
            for exp in task_exps:
                n = len(exp.doc.get("seeds") or [])
                for v in exp.doc["variants"]:
                    s = v["summary"].get(objects)
                    if s:
                        _policy_rows(table, f"{v.get('label') or v['name']} (experiment, {n} seed{'' if n == 1 else 's'}"
                                            f"{_settings(exp.doc)}{_representation(v)})", task, objects,
                                     v["context"], v.get("vibro"), s["decision"], s["overall"])
            for run, d in [(r, d) for r, d in docs if d["task"] == task and d["objects"] == objects]:
                vision = "" if d.get("vibro", True) else ", vision only"
                _policy_rows(table, f"{d['context']} context{vision} ({run.label})", task, objects, d["context"],
                             d.get("vibro"), d["decision"], d["overall"])
                for name, s in sorted((d.get("per_strategy") or {}).items()):
                    sd, so = s.get("decision"), s.get("overall")
                    strat.add(f"{run.label} / {d['context']} / {objects} / {name}",
                              fmt_count(sd["success"], sd["total"]) if sd else "–", fmt_rate(sd["success"], sd["total"]) if sd else "–",
                              fmt_count(so["success"], so["total"]) if so else "–", fmt_rate(so["success"], so["total"]) if so else "–")
        sec.tables.append(table)
        if strat.rows:
            sec.tables.append(strat)
        episodes = _episode_table(task, [(r, d) for r, d in docs if d["task"] == task])
        if episodes is not None:
            sec.tables.append(episodes)
    every = _policy_all_tasks(exps)
    if every is not None:
        sec.tables.append(every)
    return sec


def paper(inputs: Inputs, out: Path) -> Section:
    """The paper's numbers in its own layouts, always shown, always labelled."""
    sec = Section("paper", f"The paper's numbers ({_PAPER_WHERE})",
                  "Real-robot results from the paper (Franka Panda, contact microphones in fin-ray fingers, 136 "
                  "exploration trials, eight seeds). They are not produced by this toolkit's synthetic world and "
                  "are shown only for comparison.")
    t = Table("paper-rep-ablation", f"rep-ablation (paper, {_PAPER_WHERE})", _HEAD)
    group = ""
    for ref in REP_ABLATION:
        if ref.group != group:
            t.heading(ref.group)
            group = ref.group
        for split in ("seen", "unseen"):
            t.add(f"{ref.label} ({_SPLIT_TAG[split]})", *(fmt_mean_std(*getattr(ref, split)[c]) for c in COLUMNS), paper=True)
    sec.tables.append(t)
    t = Table("paper-multiseed", f"multiseed (paper, {_PAPER_WHERE})", _HEAD)
    for ref in MULTISEED:
        for split in ("seen", "unseen"):
            t.add(f"{ref.label} ({_SPLIT_TAG[split]})", *(fmt_mean_std(*getattr(ref, split)[c]) for c in COLUMNS), paper=True)
    sec.tables.append(t)
    t = Table("paper-vocab", f"Open-vocabulary decoding (paper, {_PAPER_WHERE})", ("Vocabulary", "Seen", "Unseen"))
    for v, (s, u) in VOCAB_ACCURACY.items():
        t.add(v, f"{s:.2f}", f"{u:.2f}", paper=True)
    sec.tables.append(t)
    for task, rows in POLICY_RESULTS.items():
        t = Table(f"paper-policy-{task}", f"policy-results-all, {task} (paper, {_PAPER_WHERE})", _POLICY_HEAD)
        objects = ""
        for r in rows:
            if r.objects != objects:
                t.heading(f"{r.objects.capitalize()} objects")
                objects = r.objects
            t.add(r.label, fmt_count(*r.strategy), fmt_rate(*r.strategy), fmt_count(*r.overall), fmt_rate(*r.overall), paper=True)
        sec.tables.append(t)
    t = Table("paper-policy-all-tasks", f"policy-results-all summed over the tasks that have the row (paper, {_PAPER_WHERE})",
              _POLICY_HEAD)
    for objects in ("seen", "unseen"):
        t.heading(f"{objects.capitalize()} objects")
        labels: dict[str, list] = {}
        for rows in POLICY_RESULTS.values():
            for r in rows:
                if r.objects == objects:
                    labels.setdefault(r.label, []).append(r)
        for label, same in labels.items():
            st = [sum(r.strategy[i] for r in same) for i in (0, 1)]
            ov = [sum(r.overall[i] for r in same) for i in (0, 1)]
            t.add(f"{label} ({', '.join(r.task for r in same)})", fmt_count(*st), fmt_rate(*st), fmt_count(*ov),
                  fmt_rate(*ov), paper=True)
    sec.tables.append(t)
    return sec


#: Section builders in page order.
SECTIONS = (
    ("accuracy", "Per-axis property accuracy", accuracy),
    ("confusion", "Confusion matrices", confusion),
    ("vocab", "Open-vocabulary decoding", vocab),
    ("stream", "Accuracy vs exploration time", stream),
    ("embedding", "Embedding space", embedding),
    ("tokens", "Token selection", tokens),
    ("policy", "Policy results", policy),
    ("training", "Training", training),
    ("paper", "The paper's numbers", paper),
)

assert all(a in COLUMNS for a in AXES)
