"""``ingest``: recordings -> the dataset store, in parallel, atomically, and only when needed.

1. find the recordings (:mod:`tactilecli.dataset.sources`), give each its split (see
   :func:`resolve_split`), skip captures whose end record says they were interrupted or failed
   (unless ``include_interrupted``), and hash the rest (sha256);
2. if ``OUT/manifest.json`` lists the same sources (path, sha256, split) and the same options,
   return at once: nothing to do;
3. process each recording (:func:`tactilecli.dataset.trial.process_trial`) in ``jobs`` worker
   processes, each writing its trial's arrays to a staging folder;
4. append the trials, in input order, to the store's arrays (streamed: memory stays bounded by
   one trial) and tables; merge the normalisation moments of the ``train`` split (or of every
   trial when there is no ``train`` split);
5. :func:`tactilecli.dataset.store.write_store` renames the finished folder into place.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tactilecli import errors as _errors
from tactilecli.dataset._npy import NpyAppender
from tactilecli.dataset.sources import Source, discover, sha256_of
from tactilecli.dataset.store import FORMAT_VERSION, TRIAL_COLUMNS, write_store
from tactilecli.dataset.trial import TrialOptions, init_worker, run_worker
from tactilecli.dataset.windows import WindowConfig
from tactilecli.errors import ConfigError, DatasetError, TactileError
from tactilecli.features.logmel import LogMelConfig
from tactilecli.features.stats import Moments
from tactilecli.progress import ProgressFn

__all__ = ["DEFAULT_SPLIT", "ingest", "resolve_split"]

#: Split given to trials whose recording names none, from inputs without a benchmark manifest,
#: when ``split`` is not set.
DEFAULT_SPLIT = "train"


def _valid_split(name: object) -> bool:
    return isinstance(name, str) and bool(name.strip()) and "/" not in name


def resolve_split(source: Source, recorded: str | None, split: str | None, *, force_split: bool = False
                  ) -> tuple[str, str]:
    """The split of one recording and where it came from (``benchmark.json`` | ``--split`` |
    ``metadata`` | ``default``).

    A recording's own ``tactilecli.trial`` ``split`` wins over the default; a benchmark listing
    or an explicit ``split`` that contradicts it is a :class:`DatasetError` unless
    ``force_split``, which makes the listing or ``split`` win.
    """
    if recorded is not None and not _valid_split(recorded):
        raise DatasetError(f"{source.path}: tactilecli.trial split {recorded!r} (expected a name like train, "
                           "seen, unseen)")
    if source.listed:
        assert source.split is not None
        if recorded is not None and recorded != source.split and not force_split:
            raise DatasetError(
                f"{source.path}: benchmark.json lists it under split {source.split!r}, but its tactilecli.trial "
                f"metadata says {recorded!r} (fix the listing, or pass --force-split to use the listing)")
        return source.split, "benchmark.json"
    if split is not None:
        if recorded is not None and recorded != split and not force_split:
            raise DatasetError(
                f"{source.path}: --split {split!r}, but its tactilecli.trial metadata says split {recorded!r} "
                "(leave --split out to keep the recorded split, or pass --force-split to override it)")
        return split, "--split"
    if recorded is not None:
        return recorded, "metadata"
    return DEFAULT_SPLIT, "default"


def _recording_facts(path: Path) -> tuple[str | None, dict[str, Any] | None]:
    """A recording's own split and end record (MCAP metadata; nothing for other formats)."""
    from tactilecli.recording.inspect import read_mcap_metadata, trial_end

    if path.is_dir():
        return None, None
    meta = read_mcap_metadata(path)
    return meta.get("tactilecli.trial", {}).get("split"), trial_end(meta)


def _end_warning(path: Path, end: dict[str, Any], included: bool) -> str:
    what = f"{path.name}: capture {end['status']}"
    details = [str(end[k]) for k in ("reason", "stopped_in") if end.get(k)]
    if end.get("procedures_total"):
        details.append(f"{end.get('procedures_done', '?')}/{end['procedures_total']} procedures")
    if details:
        what += f" ({'; '.join(details)})"
    return what + ("; ingested (--include-interrupted)" if included else
                   "; skipped (--include-interrupted ingests it)")


def _topic_map_key(topic_map: Any) -> Any:
    """What about the topic map decides the result: a built-in name, or a file's sha256."""
    if topic_map is None:
        return "tactilecli"
    if isinstance(topic_map, (str, Path)):
        p = Path(topic_map)
        if p.is_file():
            return {"file": str(p), "sha256": sha256_of(p)}
        return str(topic_map)
    return {"map": asdict(topic_map)}


def _options_doc(options: TrialOptions, topic_map: Any) -> dict[str, Any]:
    return {
        "format_version": FORMAT_VERSION,
        "windows": options.windows.to_dict(),
        "logmel": options.logmel.to_dict(),
        "topic_map": _topic_map_key(topic_map),
    }


def _up_to_date(out: Path, sources: list[dict[str, Any]], options: dict[str, Any]) -> dict[str, Any] | None:
    mfile = out / "manifest.json"
    if not mfile.is_file():
        return None
    try:
        manifest = json.loads(mfile.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if manifest.get("format") != "tactilecli-dataset" or manifest.get("version") != FORMAT_VERSION:
        return None
    old = [(s.get("path"), s.get("sha256"), s.get("split")) for s in manifest.get("sources", [])]
    new = [(s["path"], s["sha256"], s["split"]) for s in sources]
    if old != new or manifest.get("options") != options:
        return None
    if not all((out / f"{n}.npy").is_file() for n in ("mel", "wrench", "velocity")):
        return None
    return manifest


def _raise(result: dict[str, Any]) -> None:
    cls = getattr(_errors, result.get("error", ""), None)
    if not (isinstance(cls, type) and issubclass(cls, TactileError)):
        cls = TactileError
    raise cls(result["message"])


def ingest(
    inputs: Sequence[str | Path],
    out: str | Path,
    *,
    jobs: int = 1,
    split: str | None = None,
    topic_map: str | Path | None = None,
    window_s: float = 0.5,
    hop_s: float = 0.25,
    logmel: LogMelConfig | None = None,
    force: bool = False,
    force_split: bool = False,
    include_interrupted: bool = False,
    on_progress: ProgressFn | None = None,
) -> dict[str, Any]:
    """Ingest recordings into the dataset store at ``out``; returns a summary (JSON-able).

    ``split``: for benchmark folders, ingest only that split; otherwise the split name of every
    trial whose recording names none (default ``"train"``). A recording's own
    ``tactilecli.trial`` split is kept; a ``split`` that contradicts it is an error unless
    ``force_split``. Captures whose ``tactilecli.trial_end`` status is interrupted or failed are
    skipped with a warning unless ``include_interrupted``. ``force``: rebuild even when the store
    is up to date. Summary keys: dataset, up_to_date, n_trials, n_windows, n_valid, splits
    {name: n_trials}, split_origins {benchmark.json | --split | metadata | default: n_trials},
    skipped [{path, status}], n_mics, sample_rate, warnings, streams (repair counts summed), time_s.
    """
    t0 = time.perf_counter()
    out = Path(out)
    if not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"--jobs {jobs!r} (expected an integer >= 1)")
    if split is not None and not (isinstance(split, str) and split.strip() and "/" not in split):
        raise ConfigError(f"--split {split!r} (expected a name like train, seen, unseen)")
    options = TrialOptions(
        windows=WindowConfig(window_s=window_s, hop_s=hop_s),
        logmel=logmel or LogMelConfig(),
        topic_map=None if topic_map is None else str(topic_map),
    )
    from tactilecli.recording import load_topic_map

    load_topic_map(options.topic_map)  # a bad map fails before any work
    found = discover(list(inputs), split=split)
    kept: list[Source] = []
    splits: list[tuple[str, str]] = []
    skipped: list[dict[str, Any]] = []
    notes: list[str] = []
    for s in found:
        recorded, end = _recording_facts(s.path)
        resolved = resolve_split(s, recorded, split, force_split=force_split)
        if end is not None and end.get("status") in ("interrupted", "failed"):
            notes.append(_end_warning(s.path, end, include_interrupted))
            if not include_interrupted:
                skipped.append({"path": str(s.path), "status": end["status"]})
                continue
        kept.append(s)
        splits.append(resolved)
    if not kept:
        raise DatasetError(f"no recordings left to ingest: {len(skipped)} interrupted or failed "
                           f"capture{'s' if len(skipped) != 1 else ''} (--include-interrupted ingests them)")
    found = kept
    progress = on_progress or (lambda done, total, status: None)
    progress(0, len(found), "hashing")
    sources: list[dict[str, Any]] = []
    for s, (name, _origin) in zip(found, splits):
        sources.append({"path": str(s.path), "sha256": sha256_of(s.path), "split": name})
    origins: dict[str, int] = {}
    for _name, origin in splits:
        origins[origin] = origins.get(origin, 0) + 1
    extra: dict[str, Any] = {"split_origins": origins, "skipped": skipped, "notes": notes}
    opts_doc = _options_doc(options, topic_map)
    if not force:
        manifest = _up_to_date(out, sources, opts_doc)
        if manifest is not None:
            progress(len(found), len(found), "up to date")
            return _summary(out, manifest, up_to_date=True, time_s=time.perf_counter() - t0, **extra)

    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(out)
    staging = out.with_name(f".{out.name}.staging-{os.getpid()}")
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    try:
        manifest = _build(found, sources, options, opts_doc, out, staging, jobs, progress)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return _summary(out, manifest, up_to_date=False, time_s=time.perf_counter() - t0, **extra)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale(out: Path) -> None:
    """Remove what a killed ingest of ``out`` left behind (staging/partial folders of dead pids)."""
    for pattern in (f".{out.name}.staging-*", f"{out.name}.partial-*", f"{out.name}.old-*"):
        for p in out.parent.glob(pattern):
            suffix = p.name.rsplit("-", 1)[-1]
            if suffix.isdigit() and int(suffix) != os.getpid() and not _pid_alive(int(suffix)) and p.is_dir():
                shutil.rmtree(p, ignore_errors=True)


def _summary(out: Path, manifest: dict[str, Any], *, up_to_date: bool, time_s: float,
             split_origins: dict[str, int], skipped: list[dict[str, Any]], notes: list[str]) -> dict[str, Any]:
    return {
        "dataset": str(out),
        "up_to_date": up_to_date,
        "n_trials": manifest["n_trials"],
        "n_windows": manifest["n_windows"],
        "n_valid": manifest.get("n_valid"),
        "splits": manifest.get("split_counts", {}),
        "split_origins": split_origins,
        "skipped": skipped,
        "n_mics": manifest.get("n_mics"),
        "sample_rate": manifest["sample_rates"]["audio"],
        "arrays": manifest["arrays"],
        "warnings": notes + manifest.get("warnings", []),
        "streams": manifest.get("streams", {}),
        "time_s": round(time_s, 3),
    }


def _build(found: list[Source], sources: list[dict[str, Any]], options: TrialOptions, opts_doc: dict[str, Any],
           out: Path, staging: Path, jobs: int, progress: ProgressFn) -> dict[str, Any]:
    n = len(found)
    opts_json = json.dumps({"windows": options.windows.to_dict(), "logmel": options.logmel.to_dict(),
                            "topic_map": options.topic_map})
    results: dict[int, dict[str, Any]] = {}
    assembler = _Assembler(staging, sources)
    done = 0
    progress(0, n, "ingesting")
    if jobs == 1 or n == 1:
        for i, s in enumerate(found):
            results[i] = json.loads(run_worker(str(s.path), str(staging / f"t{i}"), opts_json))
            if "error" in results[i]:
                _raise(results[i])
            assembler.feed(results)
            done += 1
            progress(done, n, s.path.name)
    else:
        from tactilecli.parallel import worker_pool

        with worker_pool(min(jobs, n), initializer=init_worker) as pool:
            futures: dict[Future[str], int] = {
                pool.submit(run_worker, str(s.path), str(staging / f"t{i}"), opts_json): i for i, s in enumerate(found)
            }
            pending = set(futures)
            # on an error or Ctrl-C the pool cancels the rest and terminates its workers
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    i = futures[fut]
                    results[i] = json.loads(fut.result())
                    if "error" in results[i]:
                        _raise(results[i])
                    done += 1
                    progress(done, n, found[i].path.name)
                assembler.feed(results)
    return assembler.finish(out, options, opts_doc)


class _Assembler:
    """Appends finished trials, in input order, to the store's arrays and tables."""

    def __init__(self, staging: Path, sources: list[dict[str, Any]]) -> None:
        self.staging = staging
        self.sources = sources
        self.next = 0
        self.arrays: dict[str, NpyAppender] = {}
        self.trials: list[dict[str, Any]] = []
        self.windows: list[pd.DataFrame] = []
        self.moments_train: dict[str, Moments | None] = {k: None for k in ("mel", "wrench", "velocity")}
        self.moments_all: dict[str, Moments | None] = dict(self.moments_train)
        self.warnings: list[str] = []
        self.streams: dict[str, dict[str, float]] = {}
        self.first = 0
        self.shape: dict[str, Any] | None = None
        self.ids: dict[str, str] = {}
        self.n_valid = 0

    def feed(self, results: dict[int, dict[str, Any]]) -> None:
        while self.next in results:
            self._append(self.next, results.pop(self.next)["ok"])
            self.next += 1

    def _append(self, i: int, r: dict[str, Any]) -> None:
        src = self.sources[i]
        tdir = self.staging / f"t{i}"
        shape = {"sample_rate": r["sample_rate"], "n_mics": r["n_mics"], "n_frames": r["n_frames"]}
        if self.shape is None:
            self.shape = shape
            self.arrays = {}
            for name in ("mel", "wrench", "velocity"):
                arr = np.load(tdir / f"{name}.npy", mmap_mode="r")
                self.arrays[name] = NpyAppender(self.staging / f"{name}.npy", arr.dtype, arr.shape[1:])
                del arr
        elif shape != self.shape:
            raise DatasetError(
                f"{src['path']}: audio {shape['sample_rate']} Hz with {shape['n_mics']} mics, but "
                f"{self.sources[0]['path']} has {self.shape['sample_rate']} Hz with {self.shape['n_mics']} mics "
                "(expected every recording of one dataset alike)"
            )
        tid = r["trial"]["trial_id"]
        if tid in self.ids:
            raise DatasetError(
                f"{src['path']}: trial id {tid!r} is also the id of {self.ids[tid]} (expected unique trial ids)"
            )
        self.ids[tid] = src["path"]
        for name, app in self.arrays.items():
            app.append_file(tdir / f"{name}.npy")
        shutil.rmtree(tdir, ignore_errors=True)
        nw = int(r["trial"]["n_windows"])
        row = {"trial_id": tid, "split": src["split"], "source": src["path"], "sha256": src["sha256"],
               **{k: v for k, v in r["trial"].items() if k != "trial_id"}, "first_window": self.first}
        self.trials.append({c: row.get(c) for c in TRIAL_COLUMNS})
        w = pd.DataFrame(r["windows"])
        w.insert(0, "trial_id", tid)
        self.windows.append(w)
        self.first += nw
        self.n_valid += int(r["n_valid"])
        for name, state in r["moments"].items():
            m = Moments.from_state(state)
            for bucket in ([self.moments_all, self.moments_train] if src["split"] == "train" else [self.moments_all]):
                merged = bucket[name]
                if merged is None:
                    merged = bucket[name] = Moments(m.channels)
                merged.merge(m)
        self.warnings.extend(r["warnings"])
        for stream, counts in r["streams"].items():
            acc = self.streams.setdefault(stream, {})
            for k, v in counts.items():
                acc[k] = acc.get(k, 0) + v

    def finish(self, out: Path, options: TrialOptions, opts_doc: dict[str, Any]) -> dict[str, Any]:
        assert self.shape is not None, "no trial assembled"
        for app in self.arrays.values():
            app.close()
        trials = pd.DataFrame(self.trials, columns=list(TRIAL_COLUMNS))
        trials["n_windows"] = trials["n_windows"].astype("int64")
        trials["first_window"] = trials["first_window"].astype("int64")
        windows = pd.concat(self.windows, ignore_index=True) if self.windows else pd.DataFrame()
        if len(windows):
            windows = windows.astype({"window_index": "int32", "ep_index": "int32", "valid": "bool",
                                      "end_ns": "int64", "start_s": "float64", "end_s": "float64"})
        has_train = any(s["split"] == "train" for s in self.sources)
        bucket = self.moments_train if has_train else self.moments_all
        stats: dict[str, Any] = {
            name: (bucket[name] or Moments(1 if name == "mel" else (6 if name == "wrench" else 3))).to_dict(
                scalar=(name == "mel"))
            for name in ("mel", "wrench", "velocity")
        }
        stats["count"] = {name: (m.count if m else 0) for name, m in bucket.items()}
        stats["split"] = "train" if has_train else None
        split_counts: dict[str, int] = {}
        for s in self.sources:
            split_counts[s["split"]] = split_counts.get(s["split"], 0) + 1
        sources = [{**s, "trial_id": t["trial_id"]} for s, t in zip(self.sources, self.trials)]
        lm = options.logmel
        extra = {
            "sample_rates": {"audio": self.shape["sample_rate"], "wrench": options.windows.rate_hz,
                             "velocity": options.windows.rate_hz},
            "window_s": options.windows.window_s,
            "hop_s": options.windows.hop_s,
            "samples_per_window": {"audio": options.windows.n_audio(self.shape["sample_rate"]),
                                   "wrench": options.windows.n_vector, "velocity": options.windows.n_vector},
            "features": {**lm.to_dict(), "sample_rate": self.shape["sample_rate"]},
            "sources": sources,
            "options": opts_doc,
            "n_valid": self.n_valid,
            "split_counts": split_counts,
            "streams": self.streams,
            "warnings": self.warnings,
        }
        write_store(out, trials=trials, windows=windows,
                    arrays={name: self.staging / f"{name}.npy" for name in ("mel", "wrench", "velocity")},
                    stats=stats, extra_manifest=extra)
        return json.loads((out / "manifest.json").read_text())
