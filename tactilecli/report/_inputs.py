"""Finding and reading what the other stages wrote: runs, experiments, single result files.

An input is one of

- a representation or policy run folder ``RUN/`` (``metrics.json``, ``eval/``, ``decode/``,
  ``stream/``, ``embed/``, ``rollouts/``; any subset),
- an experiment folder ``DIR/`` with ``experiment.json``: a representation suite (its per-seed
  runs under ``DIR/runs/<variant>/seed<k>/`` are read as runs of that variant) or a
  ``policy-experiment`` (its summed counts are used, its runs are not read again),
- one result file (``*.json`` with a known ``kind``, or an embedding ``*.parquet``),
- a probe folder (``tactilecli probe --out DIR``: ``probe.json`` beside one folder per row, each
  read as a run labelled ``probe <features>-<classifier>``).

Nothing here computes a metric; it reads and checks shapes. A missing file is simply absent;
a present file that is not ours, or is malformed, is a :class:`~tactilecli.errors.ConfigError`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tactilecli.errors import ConfigError
from tactilecli.jsonio import read_json
from tactilecli.report._shapes import check

__all__ = ["Experiment", "Inputs", "Run", "load_inputs"]

_SEED_DIR = re.compile(r"^seed[_-]?(\d+)$")
_RUN_MARKERS = ("metrics.json", "config.json", "eval", "decode", "stream", "embed", "rollouts")
_FOLDER_KIND = {"eval": "evaluation", "decode": "decode", "stream": "stream", "rollouts": "policy-evaluation"}


@dataclass
class Run:
    """What one run folder holds. ``label`` groups runs of one variant; ``seed`` is from ``seed<k>``."""

    path: Path
    label: str
    seed: int | None = None
    config: dict[str, Any] | None = None
    metrics: dict[str, Any] | None = None
    evals: dict[str, dict[str, Any]] = field(default_factory=dict)  # split -> evaluation
    decodes: dict[tuple[str, str], dict[str, Any]] = field(default_factory=dict)  # (vocab, split) -> decode
    streams: dict[str, dict[str, Any]] = field(default_factory=dict)  # split -> stream
    embeds: dict[str, Path] = field(default_factory=dict)  # split -> parquet
    rollouts: list[dict[str, Any]] = field(default_factory=list)
    policy_metrics: dict[str, Any] | None = None  # a policy run's metrics.json (train-policy)

    @property
    def anchors(self) -> Path | None:
        p = self.path / "anchors.safetensors"
        return p if p.is_file() else None

    def is_empty(self) -> bool:
        return not (self.metrics or self.evals or self.decodes or self.streams or self.embeds or self.rollouts
                    or self.policy_metrics)


@dataclass
class Experiment:
    """An experiment document and the per-seed runs found beside it."""

    path: Path
    doc: dict[str, Any]
    runs: list[Run] = field(default_factory=list)

    @property
    def suite(self) -> str:
        return str(self.doc.get("suite") or self.doc.get("task") or self.path.name)

    @property
    def is_policy(self) -> bool:
        """A ``policy-experiment`` (counts per context) rather than a representation suite."""
        return self.doc.get("kind") == "policy-experiment"


@dataclass
class Inputs:
    runs: list[Run] = field(default_factory=list)
    experiments: list[Experiment] = field(default_factory=list)

    def all_runs(self) -> list[Run]:
        """Top-level runs, then the per-seed runs of every experiment."""
        return [*self.runs, *(r for e in self.experiments for r in e.runs)]


def _run_label(path: Path) -> tuple[str, int | None]:
    m = _SEED_DIR.match(path.name)
    if m:
        return path.parent.name or path.name, int(m.group(1))
    return path.name or str(path), None


def _add_file(run: Run, path: Path, doc: dict[str, Any], kind: str) -> None:
    if kind == "train-rep":
        run.metrics = doc
    elif kind == "train-policy":
        run.policy_metrics = doc
    elif kind == "evaluation":
        run.evals[str(doc["split"])] = doc
    elif kind == "decode":
        run.decodes[(str(doc["vocab"]), str(doc["split"]))] = doc
    elif kind == "stream":
        run.streams[str(doc["split"])] = doc
    elif kind == "policy-evaluation":
        run.rollouts.append(doc)
    else:  # pragma: no cover - experiment documents are handled by the caller
        raise ConfigError(f"{path}: a {kind!r} document cannot be part of a run")


def _check_parquet(path: Path) -> None:
    import pyarrow.parquet as pq

    try:
        names = pq.read_schema(path).names
    except Exception as exc:  # pyarrow raises ArrowInvalid/OSError for non-parquet bytes
        raise ConfigError(f"{path}: not a Parquet file ({type(exc).__name__}: {exc})") from exc
    if "trial_id" not in names or not any(n == "embedding" or n.startswith("embedding_") for n in names):
        raise ConfigError(
            f"{path}: columns {names} are not an embedding table (expected 'trial_id' and 'embedding')"
        )


def read_run(path: Path) -> Run:
    """Read every result a run folder holds (a missing one is left out)."""
    label, seed = _run_label(path)
    run = Run(path=path, label=label, seed=seed)
    cfg = path / "config.json"
    if cfg.is_file():
        doc = read_json(cfg)
        if not isinstance(doc, dict):
            raise ConfigError(f"{cfg}: expected a JSON object (the run's resolved configuration)")
        run.config = doc
    metrics = path / "metrics.json"
    if metrics.is_file():
        doc = read_json(metrics)
        if check(doc, metrics, expect="train-rep|train-policy") == "train-policy":
            run.policy_metrics = doc  # a policy run (train-policy --out): RUN/rollouts/*.json beside it
        else:
            run.metrics = doc
    for folder, kind in _FOLDER_KIND.items():
        for f in sorted((path / folder).glob("*.json")) if (path / folder).is_dir() else ():
            doc = read_json(f)
            check(doc, f, expect=kind)
            _add_file(run, f, doc, kind)
    if (path / "embed").is_dir():
        for f in sorted((path / "embed").glob("*.parquet")):
            _check_parquet(f)
            run.embeds[f.stem] = f
    return run


def _runs_of_experiment(path: Path, suite: str, doc: dict[str, Any] | None = None) -> list[Run]:
    """Per-seed runs of an experiment, labelled ``<suite>/<variant>`` so they never pool with other runs.

    A suite of ``experiment all`` has no ``runs/`` of its own: its variants' ``run`` fields point
    at the shared runs (``../runs/<suite>-<variant>``)."""
    runs_dir = path / "runs"
    if not runs_dir.is_dir():
        variant_dirs: dict[Path, str] = {}
        for v in (doc or {}).get("variants", []):
            run_dir = (path / str(v.get("run", ""))).resolve()
            if v.get("run") and run_dir.is_dir():
                variant_dirs.setdefault(run_dir, str(v.get("name")))
        runs = []
        for run_dir, name in variant_dirs.items():
            for seed_dir in sorted(p for p in run_dir.iterdir() if p.is_dir() and _SEED_DIR.match(p.name)):
                run = read_run(seed_dir)
                run.label = f"{suite}/{name}"
                if not run.is_empty():
                    runs.append(run)
        return runs
    runs = []
    for variant in sorted(p for p in runs_dir.iterdir() if p.is_dir()):
        for seed_dir in sorted(p for p in variant.iterdir() if p.is_dir() and _SEED_DIR.match(p.name)):
            run = read_run(seed_dir)
            run.label = f"{suite}/{variant.name}"
            if not run.is_empty():
                runs.append(run)
    return runs


def _suite(doc: dict[str, Any], path: Path) -> str:
    return str(doc.get("suite") or doc.get("task") or path.name)


def load_inputs(inputs: list[Path]) -> Inputs:
    """Classify and read every input; raise :class:`ConfigError` on the first bad one."""
    if not inputs:
        raise ConfigError("report: no INPUT given (expected one or more run folders, experiment folders or result files)")
    result = Inputs()
    loose: dict[Path, Run] = {}
    for raw in inputs:
        path = Path(raw)
        if not path.exists():
            raise ConfigError(f"{path}: no such file or directory (expected a run folder, an experiment folder or a result file)")
        if path.is_dir():
            exp = path / "experiment.json"
            if exp.is_file():
                doc = read_json(exp)
                kind = check(doc, exp, expect="experiment|policy-experiment")
                runs = _runs_of_experiment(path, _suite(doc, path), doc) if kind == "experiment" else []
                result.experiments.append(Experiment(path, doc, runs))
                continue
            if (path / "probe.json").is_file():  # `tactilecli probe --out DIR`: one run per probe row
                for row in sorted(p for p in path.iterdir() if (p / "eval").is_dir()):
                    run = read_run(row)
                    run.label = f"probe {row.name}"
                    result.runs.append(run)
                continue
            if not any((path / m).exists() for m in _RUN_MARKERS):
                raise ConfigError(
                    f"{path}: not a tactilecli run or experiment (expected experiment.json, or one of "
                    f"{', '.join(_RUN_MARKERS)} inside)"
                )
            result.runs.append(read_run(path))
            continue
        if path.suffix == ".parquet":
            _check_parquet(path)
            root = path.parent.parent if path.parent.name == "embed" else path.parent
            run = loose.setdefault(root, Run(root, *_run_label(root)))
            run.embeds[path.stem] = path
            continue
        doc = read_json(path)
        kind = check(doc, path)
        if kind in ("experiment", "policy-experiment"):
            runs = _runs_of_experiment(path.parent, _suite(doc, path.parent), doc) if kind == "experiment" else []
            result.experiments.append(Experiment(path.parent, doc, runs))
            continue
        root = path.parent.parent if path.parent.name in (*_FOLDER_KIND, "embed") else path.parent
        run = loose.setdefault(root, Run(root, *_run_label(root)))
        _add_file(run, path, doc, kind)
    result.runs.extend(loose.values())
    return result
