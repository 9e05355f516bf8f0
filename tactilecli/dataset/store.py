"""The dataset store: a folder of Parquet tables and memory-mappable ``.npy`` arrays.

Layout (docs/architecture.md, docs/dataset.md; manifest schema in
``tactilecli/schemas/dataset-manifest.schema.json``)::

    DATASET/
      manifest.json     format "tactilecli-dataset", version, counts, rates, arrays, sources
      trials.parquet    one row per trial
      windows.parquet   one row per window; a trial's windows are contiguous rows in time order
      mel.npy           float32 (N, n_mics, 64, 69)  log-mel dB
      wrench.npy        float32 (N, 50, 6)           fx fy fz tx ty tz (N, N m), 100 Hz
      velocity.npy      float32 (N, 50, 3)           vx vy vz (m/s), 100 Hz
      stats.json        normalisation statistics

A store is written under ``DATASET.partial-<pid>`` and renamed into place when complete, so a
folder named ``DATASET`` with a ``manifest.json`` is always finished.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tactilecli.errors import DatasetError
from tactilecli.jsonio import read_doc, to_jsonable, write_json
from tactilecli.schemas import load_schema

__all__ = [
    "ARRAY_NAMES",
    "FORMAT",
    "FORMAT_VERSION",
    "TRIAL_COLUMNS",
    "WINDOW_COLUMNS",
    "Dataset",
    "open_dataset",
    "read_manifest",
    "write_store",
]

FORMAT = "tactilecli-dataset"
FORMAT_VERSION = 1

#: The arrays every store holds, in manifest order.
ARRAY_NAMES: tuple[str, ...] = ("mel", "wrench", "velocity")

TRIAL_COLUMNS: tuple[str, ...] = (
    "trial_id", "split", "source", "sha256", "object_id",
    "content", "fill", "material", "rigidity",
    "duration_s", "n_windows", "first_window",
)
WINDOW_COLUMNS: tuple[str, ...] = (
    "trial_id", "window_index", "start_s", "end_s", "ep", "ep_index", "valid",
)

# Manifest fields the store fills from the toolkit's defaults when a caller does not give them.
_DEFAULT_FIELDS: dict[str, Any] = {
    "sample_rates": {"audio": 44100, "wrench": 100, "velocity": 100},
    "window_s": 0.5,
    "hop_s": 0.25,
    "sources": [],
}


def _validate_manifest(manifest: Mapping[str, Any], where: Path) -> None:
    import jsonschema

    # Package data (tactilecli/schemas/): an installation without it is an error, not a skip.
    schema = load_schema("dataset-manifest", error=DatasetError)
    try:
        jsonschema.validate(manifest, schema)
    except jsonschema.ValidationError as exc:
        key = "/".join(str(p) for p in exc.absolute_path) or "(top level)"
        raise DatasetError(f"{where}: manifest field {key}: {exc.message}") from exc


def _check_tables(trials: pd.DataFrame, windows: pd.DataFrame, n_rows: int) -> None:
    missing = [c for c in TRIAL_COLUMNS if c not in trials.columns]
    if missing:
        raise DatasetError(f"trials table: missing columns {missing} (expected {list(TRIAL_COLUMNS)})")
    missing = [c for c in WINDOW_COLUMNS if c not in windows.columns]
    if missing:
        raise DatasetError(f"windows table: missing columns {missing} (expected {list(WINDOW_COLUMNS)})")
    if len(windows) != n_rows:
        raise DatasetError(f"windows table has {len(windows)} rows but the arrays have {n_rows} (expected equal)")
    if trials["trial_id"].duplicated().any():
        dup = trials.loc[trials["trial_id"].duplicated(), "trial_id"].iloc[0]
        raise DatasetError(f"trials table: trial_id {dup!r} appears twice (expected unique ids)")
    total = int(trials["n_windows"].sum()) if len(trials) else 0
    if total != n_rows:
        raise DatasetError(f"trials table: n_windows sums to {total} but there are {n_rows} windows")
    win_ids = windows["trial_id"].to_numpy()
    for row in trials.itertuples(index=False):
        first, n = int(row.first_window), int(row.n_windows)
        if first < 0 or first + n > n_rows:
            raise DatasetError(
                f"trials table: trial {row.trial_id!r} rows {first}..{first + n} lie outside 0..{n_rows}"
            )
        if n and not (win_ids[first:first + n] == row.trial_id).all():
            raise DatasetError(
                f"windows table: rows {first}..{first + n} are not all trial {row.trial_id!r} "
                "(expected a trial's windows as contiguous rows)"
            )


def _array_info(path: Path) -> tuple[tuple[int, ...], str]:
    try:
        arr = np.load(path, mmap_mode="r")
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path}: not a readable .npy array ({exc})") from exc
    return tuple(int(s) for s in arr.shape), str(arr.dtype)


def _replace_dir(partial: Path, out: Path) -> None:
    """Rename ``partial`` to ``out``; an existing store at ``out`` is replaced."""
    if out.exists():
        if not out.is_dir():
            raise DatasetError(f"{out}: exists and is not a folder (expected a dataset folder or nothing)")
        entries = list(out.iterdir())
        if entries and not (out / "manifest.json").is_file():
            raise DatasetError(
                f"{out}: folder exists, is not empty and holds no manifest.json; refusing to overwrite it"
            )
        old = out.with_name(f"{out.name}.old-{os.getpid()}")
        os.replace(out, old)
        os.replace(partial, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(partial, out)


def write_store(
    out: str | os.PathLike[str],
    *,
    trials: pd.DataFrame,
    windows: pd.DataFrame,
    arrays: Mapping[str, np.ndarray | str | os.PathLike[str]],
    stats: Mapping[str, Any],
    extra_manifest: Mapping[str, Any] | None = None,
) -> Path:
    """Write a dataset store atomically and return its path.

    ``arrays`` maps a name (``mel``, ``wrench``, ``velocity``, and any extra) to an array or to an
    already-written ``.npy`` file, which is moved into the store (so a caller can stream a large
    array into a memmap first). Every array's first dimension must equal ``len(windows)``.
    ``extra_manifest`` adds fields to the manifest (``sample_rates``, ``window_s``, ``hop_s``,
    ``sources`` [{path, sha256}], ``options``...); missing rate/window fields take the toolkit's
    defaults. The folder is built as ``OUT.partial-<pid>`` and renamed to ``OUT`` when complete,
    replacing an older store there.
    """
    out = Path(out)
    missing = [name for name in ARRAY_NAMES if name not in arrays]
    if missing:
        raise DatasetError(f"{out}: arrays {missing} not given (expected {list(ARRAY_NAMES)})")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f"{out.name}.partial-{os.getpid()}")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir()
    try:
        infos: dict[str, dict[str, Any]] = {}
        for name, value in arrays.items():
            dest = partial / f"{name}.npy"
            if isinstance(value, np.ndarray):
                np.save(dest, value, allow_pickle=False)
            else:
                src = Path(value)
                if not src.is_file():
                    raise DatasetError(f"{src}: array file for {name!r} does not exist")
                shutil.move(str(src), dest)
            shape, dtype = _array_info(dest)
            if dtype == "object":
                raise DatasetError(f"array {name!r}: dtype object is not allowed (expected a numeric dtype)")
            infos[name] = {"shape": list(shape), "dtype": dtype, "file": dest.name}
        n_rows = infos["mel"]["shape"][0]
        for name, info in infos.items():
            if info["shape"][0] != n_rows:
                raise DatasetError(
                    f"array {name!r} has {info['shape'][0]} rows but mel has {n_rows} (expected equal)"
                )
        trials = trials.reset_index(drop=True)
        windows = windows.reset_index(drop=True)
        _check_tables(trials, windows, n_rows)
        trials.to_parquet(partial / "trials.parquet", index=False)
        windows.to_parquet(partial / "windows.parquet", index=False)
        (partial / "stats.json").write_text(json.dumps(to_jsonable(stats, keep_nan=True), indent=2) + "\n")

        from tactilecli import __version__

        manifest: dict[str, Any] = {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "created_by": f"tactilecli {__version__}",
            "n_trials": len(trials),
            "n_windows": n_rows,
            "n_mics": int(infos["mel"]["shape"][1]) if len(infos["mel"]["shape"]) > 1 else 0,
            "splits": sorted({str(s) for s in trials["split"]}),
        }
        for key, default in _DEFAULT_FIELDS.items():
            manifest[key] = default
        manifest.update(to_jsonable(dict(extra_manifest or {}), keep_nan=True))
        manifest["arrays"] = infos
        _validate_manifest(manifest, out / "manifest.json")
        # The manifest is written last: a folder with a manifest is complete.
        write_json(partial / "manifest.json", manifest)
        _replace_dir(partial, out)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return out


def read_manifest(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of the store at ``path``; :class:`DatasetError` if it is not a finished store."""
    path = Path(path)
    if not path.exists():
        partials = sorted(path.parent.glob(f"{path.name}.partial-*")) if path.parent.exists() else []
        hint = f" (found the unfinished {partials[0].name}: an ingest was interrupted)" if partials else ""
        raise DatasetError(f"{path}: no such dataset folder{hint}")
    if not path.is_dir():
        raise DatasetError(f"{path}: not a folder (expected a dataset folder with manifest.json)")
    mfile = path / "manifest.json"
    if not mfile.is_file():
        raise DatasetError(f"{path}: no manifest.json (expected a dataset written by `tactilecli ingest`)")
    manifest = read_doc(mfile, FORMAT, error=DatasetError)
    if manifest.get("version") != FORMAT_VERSION:
        raise DatasetError(
            f"{mfile}: version {manifest.get('version')!r} (expected {FORMAT_VERSION}; re-run `tactilecli ingest`)"
        )
    _validate_manifest(manifest, mfile)
    return manifest


@dataclass
class Dataset:
    """An opened store. Arrays are read-only memmaps; tables are in memory.

    mel:      float32 [shape=(N, n_mics, 64, 69)]  log-mel dB.
    wrench:   float32 [shape=(N, 50, 6)]  N and N m.
    velocity: float32 [shape=(N, 50, 3)]  m/s.
    stats:    {"mel": {"mean", "std"}, "wrench": {"mean": [6], "std": [6]}, "velocity": {...}}.
    """

    path: Path
    manifest: dict[str, Any]
    trials: pd.DataFrame
    windows: pd.DataFrame
    mel: np.ndarray
    wrench: np.ndarray
    velocity: np.ndarray
    stats: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    """Every array of the store by name (the three above plus any extra)."""

    def __len__(self) -> int:
        return int(self.manifest["n_windows"])

    @property
    def n_mics(self) -> int:
        return int(self.mel.shape[1])

    @property
    def splits(self) -> list[str]:
        return sorted({str(s) for s in self.trials["split"]})

    def trial_slice(self, trial_id: str) -> slice:
        """Rows of one trial's windows (contiguous, in time order)."""
        rows = self.trials.index[self.trials["trial_id"] == trial_id]
        if len(rows) == 0:
            raise DatasetError(f"{self.path}: no trial {trial_id!r} (it has {len(self.trials)} trials)")
        row = self.trials.loc[rows[0]]
        first = int(row["first_window"])
        return slice(first, first + int(row["n_windows"]))

    def split(self, name: str) -> list[str]:
        """Trial ids of one split, in store order."""
        if name not in self.splits:
            raise DatasetError(f"{self.path}: no split {name!r} (splits: {', '.join(self.splits) or 'none'})")
        return [str(t) for t in self.trials.loc[self.trials["split"] == name, "trial_id"]]


def open_dataset(path: str | os.PathLike[str]) -> Dataset:
    """Open a finished store: validate its manifest and map its arrays (nothing is copied)."""
    path = Path(path)
    manifest = read_manifest(path)
    arrays: dict[str, np.ndarray] = {}
    for name, info in manifest["arrays"].items():
        file = path / info.get("file", f"{name}.npy")
        if not file.is_file():
            raise DatasetError(f"{file}: missing (the manifest lists array {name!r})")
        try:
            arr = np.load(file, mmap_mode="r", allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise DatasetError(f"{file}: not a readable .npy array ({exc})") from exc
        if list(arr.shape) != list(info["shape"]) or str(arr.dtype) != info["dtype"]:
            raise DatasetError(
                f"{file}: shape {list(arr.shape)} dtype {arr.dtype} "
                f"(manifest says {info['shape']} {info['dtype']}; the store is damaged, re-run ingest)"
            )
        arrays[name] = arr
    for name in ARRAY_NAMES:
        if name not in arrays:
            raise DatasetError(f"{path}: manifest lists no array {name!r} (expected {list(ARRAY_NAMES)})")
    tables = {}
    for name in ("trials", "windows"):
        file = path / f"{name}.parquet"
        try:
            tables[name] = pd.read_parquet(file)
        except (OSError, ValueError) as exc:
            raise DatasetError(f"{file}: cannot be read as Parquet ({exc})") from exc
    if len(tables["windows"]) != manifest["n_windows"] or len(tables["trials"]) != manifest["n_trials"]:
        raise DatasetError(
            f"{path}: tables have {len(tables['trials'])} trials / {len(tables['windows'])} windows "
            f"(manifest says {manifest['n_trials']} / {manifest['n_windows']})"
        )
    stats_file = path / "stats.json"
    try:
        stats = json.loads(stats_file.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{stats_file}: cannot be read ({exc})") from exc
    return Dataset(
        path=path,
        manifest=manifest,
        trials=tables["trials"],
        windows=tables["windows"],
        mel=arrays["mel"],
        wrench=arrays["wrench"],
        velocity=arrays["velocity"],
        stats=stats,
        arrays=arrays,
    )
