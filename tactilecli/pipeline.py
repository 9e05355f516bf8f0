"""The demo chain, stage by stage, over the library functions: ``run_demo`` runs the whole
representation pipeline on the small synthetic benchmark, then a report (``tactilecli demo``).

It sits just below ``cli`` (above ``report``, whose builder is its last stage): each stage is the
library function of one subcommand, imported when the stage runs.

Stages and what marks each complete (a complete stage is skipped, so a crashed demo resumes)::

    benchmark   OUT/benchmark/benchmark.json         tactilecli.scenes.benchmark.build_benchmark
    dataset     OUT/dataset/manifest.json            tactilecli.dataset.ingest
    train       OUT/run/model.safetensors            tactilecli.train.train_rep (resume=True once config.json exists)
    evaluate    OUT/run/eval/{seen,unseen}.json      tactilecli.evaluate.evaluate
    decode      OUT/run/decode/{paraphrases,strict}-*.json  tactilecli.evaluate.decode(vocab=...)
    stream      OUT/run/stream/{seen,unseen}.json    tactilecli.evaluate.decode(stream=True)
    embed       OUT/run/embed/{seen,unseen}.parquet  tactilecli.evaluate.embed
    report      OUT/report/index.html                tactilecli.report.build_report (always rebuilt)

A result document that a library function returns but does not write is written here, atomically,
at the path docs/architecture.md gives it.
"""

from __future__ import annotations

import importlib
import json
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tactilecli.errors import ConfigError, TactileError
from tactilecli.jsonio import to_jsonable, write_json
from tactilecli.progress import ProgressFn

__all__ = ["SPLITS", "STAGES", "DemoResult", "run_demo"]

#: Given a stage name, a context manager yielding that stage's ProgressFn (the CLI's progress bar).
StageProgress = Callable[[str], Any]

SPLITS: tuple[str, ...] = ("seen", "unseen")
#: Vocabularies decoded for the report's open-vocabulary figure (training prompts come from evaluate).
DECODE_VOCABS: tuple[str, ...] = ("paraphrases", "strict")
STAGES: tuple[str, ...] = ("benchmark", "dataset", "train", "evaluate", "decode", "stream", "embed", "report")


@dataclass
class DemoResult:
    out: Path
    report: Path
    accuracy: dict[str, dict[str, float]]  # split -> {axis..., "mean"}
    stages: list[dict[str, Any]] = field(default_factory=list)  # {"stage", "status": ran|skipped, "seconds"}
    total_s: float = 0.0


def _call(module: str, name: str) -> Callable[..., Any]:
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"demo: needs {module}.{name}, which this installation lacks ({exc})") from exc


def _doc_ok(path: Path, kind: str) -> bool:
    """A stage's JSON is complete when it parses and has the expected kind."""
    try:
        return json.loads(path.read_text(encoding="utf-8")).get("kind") == kind
    except (OSError, ValueError, AttributeError):
        return False


def _write_doc(path: Path, doc: Any, kind: str) -> None:
    """Write a returned result document unless the library already wrote a complete one."""
    if _doc_ok(path, kind):
        return
    if not isinstance(doc, dict) or doc.get("kind") != kind:
        raise ConfigError(f"demo: expected a {kind!r} document for {path}, the library returned {type(doc).__name__}"
                          f" with kind {doc.get('kind') if isinstance(doc, dict) else None!r}")
    write_json(path, to_jsonable(doc))


@contextmanager
def _no_progress(_: str) -> Iterator[ProgressFn]:
    yield lambda done, total, status: None


def run_demo(
    out: Path | str,
    *,
    jobs: int = 1,
    stage_progress: StageProgress | None = None,
    on_stage: Callable[[str, str, float], None] | None = None,
) -> DemoResult:
    """Run every stage into ``out``; skip those already complete; return accuracies and the report path.

    ``stage_progress(name)`` is entered around each stage that runs and yields its ProgressFn;
    ``on_stage(name, status, seconds)`` is called after each stage with ``"ran"`` or ``"skipped"``.
    """
    if jobs < 1:
        raise ConfigError(f"--jobs {jobs}: expected a positive number of worker processes")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder (expected a folder for the demo)")
    out.mkdir(parents=True, exist_ok=True)
    bench, data, run, report_dir = out / "benchmark", out / "dataset", out / "run", out / "report"
    progress = stage_progress or _no_progress
    result = DemoResult(out=out, report=report_dir / "index.html", accuracy={})
    t_start = time.perf_counter()

    def stage(name: str, done: bool, fn: Callable[[ProgressFn], None]) -> None:
        t0 = time.perf_counter()
        if done:
            status = "skipped"
        else:
            with progress(name) as cb:
                try:
                    fn(cb)
                except TactileError as exc:
                    raise type(exc)(f"demo stage {name}: {exc}") from exc
            status = "ran"
        secs = time.perf_counter() - t0
        result.stages.append({"stage": name, "status": status, "seconds": round(secs, 2)})
        if on_stage is not None:
            on_stage(name, status, secs)

    stage("benchmark", (bench / "benchmark.json").is_file(),
          lambda cb: _call("tactilecli.scenes.benchmark", "build_benchmark")(bench, preset="small", jobs=jobs, on_progress=cb))
    stage("dataset", (data / "manifest.json").is_file(),
          lambda cb: _call("tactilecli.dataset", "ingest")([bench], data, jobs=jobs, on_progress=cb))
    stage("train", (run / "model.safetensors").is_file(),
          lambda cb: _call("tactilecli.train", "train_rep")(
              data, run, preset="cpu", resume=(run / "config.json").is_file(), on_progress=cb))

    def items_stage(name: str, items: list[Any], path: Callable[[Any], Path], kind: str, fn: Callable[[Any], Any]) -> None:
        todo = [it for it in items if not (_doc_ok(path(it), kind) if kind else path(it).is_file())]

        def work(cb: ProgressFn) -> None:
            for i, it in enumerate(todo):
                cb(i, len(todo), "-".join(it) if isinstance(it, tuple) else str(it))
                doc = fn(it)
                if kind:
                    _write_doc(path(it), doc, kind)
                elif not path(it).is_file():
                    raise ConfigError(f"demo: {name} for {it!r} did not write {path(it)}")
            cb(len(todo), len(todo), "done")

        stage(name, not todo, work)

    items_stage("evaluate", list(SPLITS), lambda s: run / "eval" / f"{s}.json", "evaluation",
                lambda s: _call("tactilecli.evaluate", "evaluate")(run, data, split=s))
    items_stage("decode", [(v, s) for v in DECODE_VOCABS for s in SPLITS],
                lambda it: run / "decode" / f"{it[0]}-{it[1]}.json", "decode",
                lambda it: _call("tactilecli.evaluate", "decode")(run, data, split=it[1], vocab=it[0]))
    items_stage("stream", list(SPLITS), lambda s: run / "stream" / f"{s}.json", "stream",
                lambda s: _call("tactilecli.evaluate", "decode")(run, data, split=s, stream=True))
    items_stage("embed", list(SPLITS), lambda s: run / "embed" / f"{s}.parquet", "",
                lambda s: _call("tactilecli.evaluate", "embed")(run, data, split=s, out=run / "embed" / f"{s}.parquet"))

    def report(cb: ProgressFn) -> None:
        from tactilecli.report import builder

        result.report = builder.build_report_detailed([run], report_dir, on_progress=cb).index

    stage("report", False, report)
    for split in SPLITS:
        doc = json.loads((run / "eval" / f"{split}.json").read_text(encoding="utf-8"))
        result.accuracy[split] = {k: float(v) for k, v in doc["accuracy"].items() if v is not None}
    result.total_s = time.perf_counter() - t_start
    return result
