"""LeRobot v3 datasets: ``export_lerobot`` (tactilecli -> LeRobot) and ``import_lerobot`` (back).

Layout written (LeRobot's codebase version ``v3.0``, docs/lerobot.md)::

    OUT/
      meta/info.json                              codebase_version, fps, features, counts, path templates
      meta/stats.json                             per feature: min max mean std count q01 q10 q50 q90 q99
      meta/tasks.parquet                          index "task" (the task string), column task_index
      meta/episodes/chunk-000/file-000.parquet    one row per episode: tasks, length, where its frames and
                                                  video spans lie, stats/<feature>/<stat>, and tactilecli's
                                                  labels and object context
      data/chunk-000/file-000.parquet             one row per frame, one row group per episode
      videos/<key>/chunk-000/file-000.mp4         each camera, the episodes one after the other

Data files roll over at 100 MB and videos at 200 MB (``file-001`` ...; 1000 files per chunk), and an
episode never spans two files, as in LeRobot. Frame ``timestamp`` is ``frame_index / fps``; an
episode's video span is ``[from_timestamp, to_timestamp)`` in its file. Stats follow LeRobot's
rules: per episode over the frames (images per channel in [0, 1]), aggregated with weighted means,
the parallel variance, and for quantiles the lowest (q <= 50) or highest (q > 50) episode value.

A demonstration dataset (``ingest-demos``) becomes one episode per segment (one target object):
``observation.state`` and ``action`` (7 joints + gripper width), ``observation.images.ext`` and
``observation.images.wrist`` (H.264 video, or PNG image features with ``images=True``),
``observation.tactile.mel`` (the 1 s log-mel ending at the step), ``observation.target`` (the
step's target position, where the set has ``target.npy``), task = the segment's task. An
exploration dataset (``ingest``) becomes one episode per trial, one frame per window (4 Hz with the
default 0.25 s hop): ``observation.wrench`` (50, 6), ``observation.velocity`` (50, 3),
``observation.tactile.mel`` and the window's EP as a string column ``ep``.

The output is written under ``OUT.partial-<pid>`` and renamed into place when complete.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import shutil
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.errors import ConfigError, DatasetError

__all__ = ["CAMERA_KEYS", "CODEBASE_VERSION", "MEL_KEY", "export_lerobot", "import_lerobot"]

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_FILE_MB = 100
VIDEO_FILE_MB = 200
PIX_FMT = "yuv444p"  # full-resolution colour: small synthetic images lose too much at 4:2:0
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
STATE_NAMES = [*(f"fr3_joint{i}" for i in range(1, 8)), "gripper_width"]
CAMERA_KEYS = {"ext": "observation.images.ext", "wrist": "observation.images.wrist"}
MEL_KEY = "observation.tactile.mel"
TARGET_KEY = "observation.target"  # the step's target object position (m), where the demo set has it
DEFAULT_KEYS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
#: Per-episode columns of a demonstration export (the segment table less task and row bookkeeping).
DEMO_EPISODE_COLUMNS = ("segment_id", "episode_id", "split", "strategy", "object_id", "content", "fill",
                        "material", "rigidity", "object_x", "object_y", "object_z", "exploration",
                        "expert_success")
EXPLORE_EPISODE_COLUMNS = ("trial_id", "split", "source", "sha256", "object_id", "content", "fill", "material",
                           "rigidity", "duration_s")
EXPLORE_TASK = "tactile exploration: swing, shake, tap_table, tap_cavity, squeeze, slide"
ProgressFn = Callable[[int, "int | None", str], None]


def _default_features() -> dict[str, dict[str, Any]]:
    return {
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }


# -- sources ---------------------------------------------------------------------------------


@dataclass
class _Episode:
    task: str
    rows: np.ndarray  # source rows of its frames, in order
    columns: dict[str, Any]


@dataclass
class _Source:
    kind: str  # "demos" | "explorations"
    path: Path
    rate_hz: float
    features: dict[str, dict[str, Any]]  # per-frame features besides the defaults and cameras
    arrays: dict[str, Any]  # feature key -> array-like (N, ...)
    cameras: dict[str, Any] = field(default_factory=dict)  # feature key -> uint8 (N, H, W, 3)
    episodes: list[_Episode] = field(default_factory=list)
    robot_type: str = "fr3"


def _read_json(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: missing") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise DatasetError(f"{path}: top level is {type(doc).__name__} (expected an object)")
    return doc


def _open_source(path: Path) -> _Source:
    if not path.is_dir():
        raise DatasetError(f"{path}: no such dataset folder (expected a dataset from `tactilecli ingest` "
                           "or `tactilecli ingest-demos`)")
    manifest = _read_json(path / "manifest.json")
    fmt = manifest.get("format")
    if fmt == "tactilecli-demos":
        return _demo_source(path, manifest)
    if fmt == "tactilecli-dataset":
        return _exploration_source(path)
    raise DatasetError(f"{path / 'manifest.json'}: format {fmt!r} (expected 'tactilecli-demos' or 'tactilecli-dataset')")


def _demo_source(path: Path, manifest: Mapping[str, Any]) -> _Source:
    import pandas as pd

    from tactilecli.dataset.demos import load_demo_arrays

    demos: dict[str, Any] = load_demo_arrays(path)  # target is optional: the per-step target position
    try:
        seg = pd.read_parquet(path / "segments.parquet")
    except Exception as exc:  # pyarrow raises several types for a damaged or missing file
        raise DatasetError(f"{path / 'segments.parquet'}: unreadable parquet ({exc})") from exc
    missing = [c for c in ("segment_id", "task", "n_steps", "first_step", "object_x", "object_y", "object_z")
               if c not in seg.columns]
    if missing:
        raise DatasetError(f"{path / 'segments.parquet'}: missing columns {missing}")
    qpos, action, mel, ext = demos["qpos"], demos["action"], demos["mel"], demos["ext"]
    n = qpos.shape[0]
    if qpos.shape != (n, 8) or action.shape != (n, 8) or mel.ndim != 4 or ext.ndim != 4 or \
            mel.shape[0] != n or ext.shape[0] != n or demos["wrist"].shape != ext.shape:
        raise DatasetError(f"{path}: array shapes qpos {qpos.shape} action {action.shape} mel {mel.shape} ext "
                           f"{ext.shape} wrist {demos['wrist'].shape} do not fit together (expected S rows each)")
    ends = seg["first_step"].to_numpy() + seg["n_steps"].to_numpy()
    if (seg["n_steps"] <= 0).any() or (seg["first_step"] < 0).any() or (ends > n).any():
        raise DatasetError(f"{path / 'segments.parquet'}: segments point outside the {n} steps of the arrays")
    if "target" in demos and demos["target"].shape != (n, 3):
        raise DatasetError(f"{path / 'target.npy'}: shape {demos['target'].shape} (expected ({n}, 3))")
    n_mics, bins, frames = (int(s) for s in mel.shape[1:])
    features = {
        "observation.state": {"dtype": "float32", "shape": [8], "names": list(STATE_NAMES)},
        "action": {"dtype": "float32", "shape": [8], "names": list(STATE_NAMES)},
        MEL_KEY: {"dtype": "float32", "shape": [n_mics, bins, frames], "names": ["mic", "mel", "frame"]},
    }
    arrays = {"observation.state": qpos, "action": action, MEL_KEY: mel}
    if "target" in demos:
        features[TARGET_KEY] = {"dtype": "float32", "shape": [3], "names": ["x", "y", "z"]}
        arrays[TARGET_KEY] = demos["target"]
    episodes = []
    for row in seg.itertuples(index=False):
        first, n = int(row.first_step), int(row.n_steps)
        cols: dict[str, Any] = {c: getattr(row, c) if c in seg.columns else None for c in DEMO_EPISODE_COLUMNS}
        for c in ("object_x", "object_y", "object_z"):
            cols[c] = float(cols[c])
        cols["expert_success"] = bool(cols["expert_success"]) if cols["expert_success"] is not None else True
        for c in DEMO_EPISODE_COLUMNS:
            if cols[c] is None:
                cols[c] = ""
        episodes.append(_Episode(task=str(row.task), rows=np.arange(first, first + n), columns=cols))
    return _Source(
        kind="demos", path=path, rate_hz=float(manifest.get("rate_hz", 15)), features=features,
        arrays=arrays,
        cameras={CAMERA_KEYS["ext"]: ext, CAMERA_KEYS["wrist"]: demos["wrist"]}, episodes=episodes,
    )


def _exploration_source(path: Path) -> _Source:
    from tactilecli.dataset.store import open_dataset

    ds = open_dataset(path)
    hop = float(ds.manifest.get("hop_s", 0.25))
    win = ds.windows
    features: dict[str, dict[str, Any]] = {
        "observation.wrench": {"dtype": "float32", "shape": list(ds.wrench.shape[1:]),
                               "names": ["sample", "axis"]},
        "observation.velocity": {"dtype": "float32", "shape": list(ds.velocity.shape[1:]),
                                 "names": ["sample", "axis"]},
        MEL_KEY: {"dtype": "float32", "shape": list(ds.mel.shape[1:]), "names": ["mic", "mel", "frame"]},
        "ep": {"dtype": "string", "shape": [1], "names": None},
        "ep_index": {"dtype": "int64", "shape": [1], "names": None},
        "window_index": {"dtype": "int64", "shape": [1], "names": None},
        "window_start_s": {"dtype": "float64", "shape": [1], "names": None},
        "window_end_s": {"dtype": "float64", "shape": [1], "names": None},
        "valid": {"dtype": "bool", "shape": [1], "names": None},
    }
    arrays: dict[str, Any] = {
        "observation.wrench": ds.wrench, "observation.velocity": ds.velocity, MEL_KEY: ds.mel,
        "ep": win["ep"].fillna("").astype(str).to_numpy(),
        "ep_index": win["ep_index"].fillna(-1).astype(np.int64).to_numpy(),
        "window_index": win["window_index"].astype(np.int64).to_numpy(),
        "window_start_s": win["start_s"].astype(np.float64).to_numpy(),
        "window_end_s": win["end_s"].astype(np.float64).to_numpy(),
        "valid": win["valid"].astype(bool).to_numpy(),
    }
    episodes = []
    for row in ds.trials.itertuples(index=False):
        first, n = int(row.first_window), int(row.n_windows)
        if n == 0:
            continue
        cols: dict[str, Any] = {}
        for c in EXPLORE_EPISODE_COLUMNS:
            v = getattr(row, c, None)
            cols[c] = float(v) if c == "duration_s" and v is not None else ("" if v is None else str(v))
        episodes.append(_Episode(task=EXPLORE_TASK, rows=np.arange(first, first + n), columns=cols))
    return _Source(kind="explorations", path=path, rate_hz=1.0 / hop, features=features, arrays=arrays,
                   episodes=episodes)


# -- stats -----------------------------------------------------------------------------------


def _feature_stats(x: np.ndarray, *, image: bool = False) -> dict[str, np.ndarray]:
    """LeRobot's per-episode stats: over frames per element, or per channel for images ([0, 1])."""
    if image:  # (n, H, W, 3) uint8 -> per channel, shape (3, 1, 1)
        flat = x.reshape(-1, x.shape[-1]).astype(np.float64) / 255.0
        out = {"min": flat.min(0), "max": flat.max(0), "mean": flat.mean(0), "std": flat.std(0)}
        for q in QUANTILES:
            out[f"q{int(round(q * 100)):02d}"] = np.quantile(flat, q, axis=0)
        out = {k: v.reshape(-1, 1, 1) for k, v in out.items()}
        out["count"] = np.array([x.shape[0]])
        return out
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a.reshape(-1, 1)
    out = {"min": a.min(0), "max": a.max(0), "mean": a.mean(0), "std": a.std(0), "count": np.array([a.shape[0]])}
    for q in QUANTILES:
        out[f"q{int(round(q * 100)):02d}"] = np.quantile(a, q, axis=0)
    return out


def _aggregate(stats: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    counts = np.stack([s["count"] for s in stats]).astype(np.float64)
    means = np.stack([s["mean"] for s in stats])
    var = np.stack([s["std"] ** 2 for s in stats])
    total = counts.sum(0)
    c = counts
    while c.ndim < means.ndim:
        c = c[..., None]
    mean = (means * c).sum(0) / total
    variance = ((var + (means - mean) ** 2) * c).sum(0) / total
    out = {"min": np.min(np.stack([s["min"] for s in stats]), 0), "max": np.max(np.stack([s["max"] for s in stats]), 0),
           "mean": mean, "std": np.sqrt(variance), "count": total.astype(np.int64)}
    for key in stats[0]:
        if key.startswith("q") and key[1:].isdigit():
            vals = np.stack([s[key] for s in stats])
            out[key] = vals.min(0) if int(key[1:]) <= 50 else vals.max(0)
    return out


def _jsonable(stats: Mapping[str, Mapping[str, np.ndarray]]) -> dict[str, Any]:
    return {k: {s: np.asarray(v).tolist() for s, v in d.items()} for k, d in stats.items()}


# -- parquet helpers -------------------------------------------------------------------------


def _arrow_column(values: Any, feature: Mapping[str, Any]) -> Any:
    import pyarrow as pa

    dtype = feature["dtype"]
    shape = list(feature["shape"])
    if dtype == "string":
        return pa.array([str(v) for v in values], type=pa.string())
    arr = np.ascontiguousarray(np.asarray(values, dtype=np.dtype(dtype)))
    n = arr.shape[0]
    if shape == [1]:
        return pa.array(arr.reshape(n))
    flat = pa.array(arr.reshape(-1))
    if len(shape) == 1:  # datasets' List(length=d): a fixed-size list
        return pa.FixedSizeListArray.from_arrays(flat, shape[0])
    # datasets' Array2D/3D storage: nested lists, the outermost one per frame
    out = flat
    for size in reversed(shape):
        count = len(out) // size
        out = pa.ListArray.from_arrays(pa.array(np.arange(count + 1, dtype=np.int32) * size), out)
    return out


def _column_numpy(col: Any, shape: Sequence[int], dtype: str) -> np.ndarray:
    """A parquet column of fixed-shape (nested) lists as a numpy array (n, *shape)."""
    import pyarrow as pa

    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    n = len(arr)
    if isinstance(arr, pa.ExtensionArray):
        arr = arr.storage
    while pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type) or pa.types.is_large_list(arr.type):
        arr = arr.flatten()
    values = arr.to_numpy(zero_copy_only=False)
    if dtype == "string":
        return values.astype(str).reshape(n)
    shape = [int(s) for s in shape]
    if shape == [1]:
        return values.astype(dtype).reshape(n)
    try:
        return values.astype(dtype).reshape(n, *shape)
    except ValueError as exc:
        raise DatasetError(f"column of {values.size} values cannot be shaped ({n}, {shape}) ({exc})") from exc


class _RollingParquet:
    """``<root>/chunk-XXX/file-YYY.parquet`` files, one row group per write, rolled at ``limit_mb``."""

    def __init__(self, root: Path, limit_mb: float) -> None:
        self.root, self.limit = root, limit_mb * 1024 * 1024
        self.chunk, self.file, self.bytes = 0, 0, 0.0
        self.writer: Any = None
        self.schema: Any = None

    def path(self) -> Path:
        return self.root / f"chunk-{self.chunk:03d}" / f"file-{self.file:03d}.parquet"

    def place(self, nbytes: int) -> tuple[int, int]:
        """(chunk, file) the next ``nbytes`` go to: a new file when they would pass the limit."""
        if self.writer is not None and self.bytes + nbytes > self.limit:
            self.close()
            self.file += 1
            if self.file == CHUNKS_SIZE:
                self.chunk, self.file = self.chunk + 1, 0
        return self.chunk, self.file

    def write(self, table: Any) -> tuple[int, int]:
        """Append ``table`` as one row group (call ``place`` first to roll over)."""
        import pyarrow.parquet as pq

        if self.writer is None:
            self.path().parent.mkdir(parents=True, exist_ok=True)
            self.schema = table.schema
            self.writer = pq.ParquetWriter(str(self.path()), table.schema, compression="snappy")
            self.bytes = 0.0
        self.writer.write_table(table.cast(self.schema), row_group_size=max(table.num_rows, 1))
        self.bytes += table.nbytes
        return self.chunk, self.file

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


# -- video -----------------------------------------------------------------------------------


class _RollingVideo:
    """``<root>/chunk-XXX/file-YYY.mp4`` (H.264, yuv420p), episodes appended, rolled at ``limit_mb``."""

    def __init__(self, root: Path, fps: int, size: tuple[int, int], *, crf: int, limit_mb: float) -> None:
        self.root, self.fps, self.size, self.crf = root, fps, size, crf
        self.limit = limit_mb * 1024 * 1024
        self.chunk, self.file, self.frames, self.bytes = 0, 0, 0, 0
        self.container: Any = None
        self.stream: Any = None

    def path(self) -> Path:
        return self.root / f"chunk-{self.chunk:03d}" / f"file-{self.file:03d}.mp4"

    def _open(self) -> None:
        import av

        self.path().parent.mkdir(parents=True, exist_ok=True)
        self.container = av.open(str(self.path()), "w", format="mp4")
        stream = self.container.add_stream("libx264", rate=self.fps)
        stream.width, stream.height = self.size[1], self.size[0]
        stream.pix_fmt = PIX_FMT
        # a key frame every 2 frames (LeRobot's choice: fast random access); zerolatency: no B-frames
        # and no lookahead, so every frame's packet is out when the episode ends (episode spans and
        # file sizes are exact)
        stream.options = {"crf": str(self.crf), "g": "2", "preset": "medium", "tune": "zerolatency"}
        stream.codec_context.time_base = Fraction(1, self.fps)
        self.stream = stream
        self.frames = 0
        self.bytes = 0

    def append(self, frames: np.ndarray) -> tuple[int, int, float, float]:
        """Encode one episode's frames (n, H, W, 3); (chunk, file, from_timestamp, to_timestamp)."""
        import av

        if self.container is not None and self.bytes > self.limit:
            self.close()
            self.file += 1
            if self.file == CHUNKS_SIZE:
                self.chunk, self.file = self.chunk + 1, 0
        if self.container is None:
            self._open()
        start = self.frames
        for img in frames:
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
            frame.pts = self.frames
            frame.time_base = Fraction(1, self.fps)
            for packet in self.stream.encode(frame):
                self.bytes += packet.size
                self.container.mux(packet)
            self.frames += 1
        return self.chunk, self.file, start / self.fps, self.frames / self.fps

    def close(self) -> None:
        if self.container is not None:
            for packet in self.stream.encode():
                self.container.mux(packet)
            self.container.close()
            self.container = None


def _video_info(path: Path, fps: int) -> dict[str, Any]:
    import av

    with av.open(str(path)) as f:
        s = f.streams.video[0]
        return {"video.height": int(s.height), "video.width": int(s.width),
                "video.codec": str(s.codec_context.codec.canonical_name if hasattr(s.codec_context, "codec")
                                   else s.codec_context.name),
                "video.pix_fmt": str(s.codec_context.pix_fmt), "video.is_depth_map": False, "video.fps": fps,
                "video.channels": 3, "has_audio": False}


def _png(img: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img)).save(buf, format="PNG")
    return buf.getvalue()


# -- export ----------------------------------------------------------------------------------


def _stride(rate_hz: float, fps: int | None, where: Path) -> tuple[int, int]:
    native = int(round(rate_hz))
    if abs(native - rate_hz) > 1e-6 or native < 1:
        raise DatasetError(f"{where}: frame rate {rate_hz} Hz is not a whole number (LeRobot's fps is an integer)")
    if fps is None:
        return native, 1
    if isinstance(fps, bool) or not isinstance(fps, int) or fps < 1 or native % fps:
        divisors = [d for d in range(native, 0, -1) if native % d == 0]
        raise ConfigError(f"--fps {fps}: {where} is at {native} Hz; expected a rate that divides it "
                          f"({', '.join(str(d) for d in divisors)})")
    return fps, native // fps


def _prepare_out(out: Path) -> Path:
    if out.exists():
        if not out.is_dir():
            raise DatasetError(f"--out {out}: exists and is not a folder")
        if any(out.iterdir()) and not (out / "meta" / "info.json").is_file():
            raise DatasetError(f"--out {out}: folder exists, is not empty and holds no meta/info.json; "
                               "refusing to overwrite it")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f"{out.name}.partial-{os.getpid()}")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir()
    return partial


def _finish(partial: Path, out: Path) -> None:
    if out.exists():
        old = out.with_name(f"{out.name}.old-{os.getpid()}")
        os.replace(out, old)
        os.replace(partial, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(partial, out)


def export_lerobot(dataset: str | os.PathLike[str], out: str | os.PathLike[str], *, fps: int | None = None,
                   images: bool = False, crf: int = 8, repo_id: str | None = None,
                   on_progress: ProgressFn | None = None) -> dict[str, Any]:
    """Write the demonstration or exploration dataset at ``dataset`` as a LeRobot v3 dataset at ``out``.

    ``fps``: frames per second (default the dataset's own rate: 15 for demonstrations, 1/hop for
    explorations); it must divide the native rate, frames are then every k-th step. ``images``:
    cameras as PNG image features instead of H.264 video. ``crf``: x264 quality (lower is better).
    Returns a summary (kind, counts, fps, paths).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    src_path, out = Path(dataset), Path(out)
    src = _open_source(src_path)
    fps_out, step = _stride(src.rate_hz, fps, src_path)
    if not 0 <= crf <= 51:
        raise ConfigError(f"--crf {crf}: expected 0..51 (x264 quality, lower is better)")
    if not src.episodes:
        raise DatasetError(f"{src_path}: no episodes to export")
    features = _default_features()
    features.update(src.features)
    cam_feature: dict[str, dict[str, Any]] = {}
    for key, arr in src.cameras.items():
        h, w = int(arr.shape[1]), int(arr.shape[2])
        cam_feature[key] = {"dtype": "image" if images else "video", "shape": [h, w, 3],
                            "names": ["height", "width", "channels"]}
    tasks = sorted({ep.task for ep in src.episodes})
    task_index = {t: i for i, t in enumerate(tasks)}
    partial = _prepare_out(out)
    try:
        data = _RollingParquet(partial / "data", DATA_FILE_MB)
        videos = {key: _RollingVideo(partial / "videos" / key, fps_out, (int(a.shape[1]), int(a.shape[2])), crf=crf,
                                     limit_mb=VIDEO_FILE_MB)
                  for key, a in src.cameras.items() if not images}
        episode_rows: list[dict[str, Any]] = []
        all_stats: dict[str, list[dict[str, np.ndarray]]] = {}
        index = 0
        for e, ep in enumerate(src.episodes):
            rows = ep.rows[::step]
            n = int(rows.size)
            frame_index = np.arange(n, dtype=np.int64)
            values: dict[str, np.ndarray] = {
                "timestamp": (frame_index / fps_out).astype(np.float32),
                "frame_index": frame_index,
                "episode_index": np.full(n, e, np.int64),
                "index": np.arange(index, index + n, dtype=np.int64),
                "task_index": np.full(n, task_index[ep.task], np.int64),
            }
            for key in src.features:
                values[key] = np.asarray(src.arrays[key][rows])
            columns = {key: _arrow_column(values[key], features[key]) for key in values}
            ep_row: dict[str, Any] = {"episode_index": e, "tasks": [ep.task], "length": n}
            ep_stats: dict[str, dict[str, np.ndarray]] = {}
            for key, arr in src.cameras.items():
                frames = np.asarray(arr[rows])
                ep_stats[key] = _feature_stats(frames, image=True)
                if images:
                    columns[key] = pa.array([{"bytes": _png(f), "path": None} for f in frames],
                                            type=pa.struct([("bytes", pa.binary()), ("path", pa.string())]))
                else:
                    chunk, file, t0, t1 = videos[key].append(frames)
                    ep_row.update({f"videos/{key}/chunk_index": chunk, f"videos/{key}/file_index": file,
                                   f"videos/{key}/from_timestamp": t0, f"videos/{key}/to_timestamp": t1})
            names = list(values) + [k for k in src.cameras if images]
            table = pa.table({k: columns[k] for k in names})
            data.place(table.nbytes)
            chunk, file = data.write(table)
            ep_row.update({"data/chunk_index": chunk, "data/file_index": file,
                           "dataset_from_index": index, "dataset_to_index": index + n})
            for key, feat in features.items():
                if feat["dtype"] == "string":
                    continue
                ep_stats[key] = _feature_stats(values[key].astype(np.float64))
            for key, st in ep_stats.items():
                all_stats.setdefault(key, []).append(st)
                for name, v in st.items():
                    ep_row[f"stats/{key}/{name}"] = np.asarray(v).tolist()
            ep_row.update(ep.columns)
            episode_rows.append(ep_row)
            index += n
            if on_progress:
                on_progress(e + 1, len(src.episodes), f"episode {e}")
        data.close()
        for video in videos.values():
            video.close()
        features.update(cam_feature)
        if not images:
            for key in src.cameras:
                features[key]["info"] = _video_info(partial / "videos" / key / "chunk-000" / "file-000.mp4", fps_out)
        # the episode table: ``meta/episodes/chunk-000/file-000.parquet``, one row group per episode,
        # rolled like the data (the per-episode stats of the log-mel make rows large)
        meta_eps = _RollingParquet(partial / "meta" / "episodes", DATA_FILE_MB)
        for row in episode_rows:
            row["meta/episodes/chunk_index"], row["meta/episodes/file_index"] = meta_eps.chunk, meta_eps.file
            size = pa.Table.from_pylist([row]).nbytes
            row["meta/episodes/chunk_index"], row["meta/episodes/file_index"] = meta_eps.place(size)
            meta_eps.write(pa.Table.from_pylist([row]))
        meta_eps.close()
        stats = {key: _aggregate(lst) for key, lst in all_stats.items()}
        (partial / "meta" / "stats.json").write_text(json.dumps(_jsonable(stats), indent=2) + "\n")
        # the task strings as the pandas index "task", as LeRobot writes tasks.parquet
        import pandas as pd

        pd.DataFrame({"task_index": np.arange(len(tasks), dtype=np.int64)},
                     index=pd.Index(tasks, name="task")).to_parquet(partial / "meta" / "tasks.parquet")
        info = {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": src.robot_type,
            "total_episodes": len(episode_rows),
            "total_frames": index,
            "total_tasks": len(tasks),
            "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": DATA_FILE_MB,
            "video_files_size_in_mb": VIDEO_FILE_MB,
            "fps": fps_out,
            "splits": {"train": f"0:{len(episode_rows)}"},
            "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
            "video_path": None if images or not src.cameras
            else "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
            "features": features,
        }
        (partial / "meta" / "info.json").write_text(json.dumps(info, indent=4) + "\n")
        pq.read_metadata(partial / "data" / "chunk-000" / "file-000.parquet")  # readable before rename
        _finish(partial, out)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return {"kind": src.kind, "dataset": str(src_path), "out": str(out), "repo_id": repo_id or f"tactilecli/{out.name}",
            "fps": fps_out, "n_episodes": len(episode_rows), "n_frames": index, "tasks": tasks,
            "cameras": {k: v["dtype"] for k, v in cam_feature.items()}}


# -- import ----------------------------------------------------------------------------------


def _episodes_table(root: Path) -> Any:
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    if not files:
        raise DatasetError(f"{root}: no meta/episodes/chunk-*/file-*.parquet (expected a LeRobot v3 dataset)")
    try:
        tables = [pq.read_table(f) for f in files]
    except (OSError, pa.ArrowInvalid) as exc:
        raise DatasetError(f"{root / 'meta' / 'episodes'}: unreadable parquet ({exc})") from exc
    stats_free = [t.select([c for c in t.column_names if not c.startswith("stats/")]) for t in tables]
    table = pa.concat_tables(stats_free, promote_options="default")
    return table.sort_by("episode_index").to_pandas()


class _VideoReader:
    """Decodes one camera's mp4 files sequentially into the rows of a destination array."""

    def __init__(self, root: Path, key: str, template: str, fps: int) -> None:
        self.root, self.key, self.template, self.fps = root, key, template, fps
        self.jobs: dict[tuple[int, int], list[tuple[float, int, np.ndarray]]] = {}

    def add(self, chunk: int, file: int, from_ts: float, dest_start: int, frame_index: np.ndarray) -> None:
        self.jobs.setdefault((chunk, file), []).append((from_ts, dest_start, frame_index))

    def run(self, dest: np.ndarray) -> None:
        import av

        for (chunk, file), jobs in self.jobs.items():
            path = self.root / self.template.format(video_key=self.key, chunk_index=chunk, file_index=file)
            if not path.is_file():
                raise DatasetError(f"{path}: missing (the episode table points to it)")
            # video frame number (in the file) -> destination row
            want: dict[int, int] = {}
            for from_ts, start, fidx in jobs:
                base = int(round(from_ts * self.fps))
                for k, f in enumerate(fidx):
                    want[base + int(f)] = start + k
            got = 0
            try:
                with av.open(str(path)) as container:
                    stream = container.streams.video[0]
                    time_base = stream.time_base
                    if time_base is None:
                        raise DatasetError(f"{path}: the video stream has no time base")
                    for frame in container.decode(stream):
                        if frame.pts is None:
                            continue
                        n = int(round(float(frame.pts * time_base) * self.fps))
                        row = want.get(n)
                        if row is not None:
                            img = frame.to_ndarray(format="rgb24")
                            if img.shape != dest.shape[1:]:
                                raise DatasetError(f"{path}: frame {img.shape} (expected {dest.shape[1:]})")
                            dest[row] = img
                            got += 1
            except av.error.FFmpegError as exc:
                raise DatasetError(f"{path}: cannot decode ({exc})") from exc
            if got != len(want):
                raise DatasetError(f"{path}: {got} of the {len(want)} frames the episodes need were found")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _data_files(root: Path) -> list[Path]:
    files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    if not files:
        raise DatasetError(f"{root}: no data/chunk-*/file-*.parquet (expected a LeRobot v3 dataset)")
    return files


def _iter_episode_frames(root: Path, files: Sequence[Path], keys: Sequence[str]) -> Iterator[Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    for f in files:
        try:
            pf = pq.ParquetFile(f)
            have = set(pf.schema_arrow.names)
            missing = [k for k in keys if k not in have]
            if missing:
                raise DatasetError(f"{f}: no column(s) {missing} (info.json lists them as features)")
            yield pf.read(columns=list(keys))
        except (OSError, pa.ArrowInvalid) as exc:
            raise DatasetError(f"{f}: unreadable parquet ({exc})") from exc


def import_lerobot(root: str | os.PathLike[str], out: str | os.PathLike[str], *,
                   cameras: Mapping[str, str] | None = None, state_key: str = "observation.state",
                   action_key: str = "action", mel_key: str = MEL_KEY, no_tactile: bool = False,
                   on_progress: ProgressFn | None = None) -> dict[str, Any]:
    """Read the LeRobot v3 dataset at ``root`` into a demonstration dataset at ``out``.

    ``cameras`` maps ``ext`` and ``wrist`` to the dataset's camera feature keys (default
    ``observation.images.ext`` / ``observation.images.wrist``). The state and action must have 8
    values (7 joints + gripper width); ``mel_key`` the log-mel (n_mics, 64, 139), or
    ``no_tactile`` writes zeros. Episode columns with tactilecli's labels and object context
    (``object_id``, ``content``, ``fill``, ``material``, ``rigidity``, ``object_x/y/z``, ...) are
    kept; absent ones are filled (``unknown``, 0.0) and listed in the summary.
    """
    import pandas as pd
    import pyarrow as pa
    from numpy.lib.format import open_memmap

    from tactilecli.dataset.demos import FORMAT, FORMAT_VERSION, SEGMENT_COLUMNS, WINDOW_SAMPLES

    root, out = Path(root), Path(out)
    if not root.is_dir():
        raise DatasetError(f"{root}: no such folder (expected a LeRobot v3 dataset with meta/info.json)")
    info = _read_json(root / "meta" / "info.json")
    version = str(info.get("codebase_version", ""))
    if not version.startswith("v3."):
        raise DatasetError(f"{root / 'meta' / 'info.json'}: codebase_version {version!r} (expected v3.x; convert "
                           "older datasets with LeRobot's v2.1 -> v3.0 converter first)")
    feats = info.get("features")
    fps = info.get("fps")
    if not isinstance(feats, dict) or not isinstance(fps, (int, float)) or fps <= 0:
        raise DatasetError(f"{root / 'meta' / 'info.json'}: needs 'features' and a positive 'fps'")
    cams = dict(cameras or CAMERA_KEYS)
    if set(cams) != {"ext", "wrist"}:
        raise ConfigError(f"--camera: {sorted(cams)} (expected ext=KEY and wrist=KEY)")
    for role, key in cams.items():
        if key not in feats or feats[key].get("dtype") not in ("video", "image"):
            found = [k for k, v in feats.items() if v.get("dtype") in ("video", "image")]
            raise DatasetError(f"{root}: no camera feature {key!r} for {role} (cameras: {', '.join(found) or 'none'}; "
                               f"map them with --camera {role}=KEY)")
    for what, key in (("state", state_key), ("action", action_key)):
        if key not in feats:
            raise DatasetError(f"{root}: no feature {key!r} for the {what}")
        if list(feats[key].get("shape", [])) != [8]:
            raise DatasetError(f"{root}: feature {key!r} has shape {feats[key].get('shape')} (expected [8]: 7 joints "
                               "+ gripper width)")
    if not no_tactile:
        if mel_key not in feats:
            raise DatasetError(f"{root}: no feature {mel_key!r} (the 1 s log-mel per step); pass --no-tactile to "
                               "import without touch (zeros)")
        mel_shape = [int(s) for s in feats[mel_key]["shape"]]
        if len(mel_shape) != 3 or mel_shape[1:] != [64, 139]:
            raise DatasetError(f"{root}: feature {mel_key!r} has shape {mel_shape} (expected [n_mics, 64, 139])")
    else:
        mel_shape = [2, 64, 139]
    shapes = {role: [int(s) for s in feats[key]["shape"]] for role, key in cams.items()}
    for role, shp in shapes.items():
        names = feats[cams[role]].get("names") or []
        if len(shp) == 3 and shp[0] == 3 and list(names)[:1] == ["channels"]:
            shapes[role] = [shp[1], shp[2], 3]
    if shapes["ext"] != shapes["wrist"] or len(shapes["ext"]) != 3 or shapes["ext"][2] != 3:
        raise DatasetError(f"{root}: camera shapes {shapes['ext']} / {shapes['wrist']} (expected the same (H, W, 3))")
    h, w = shapes["ext"][:2]
    eps = _episodes_table(root)
    tasks_path = root / "meta" / "tasks.parquet"
    try:
        tasks_df = pd.read_parquet(tasks_path)
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise DatasetError(f"{tasks_path}: unreadable parquet ({exc})") from exc
    task_of = {int(i): str(t) for t, i in zip(tasks_df.index if "task" not in tasks_df.columns else tasks_df["task"],
                                               tasks_df["task_index"])}
    n_total = int(eps["length"].sum())
    filled = sorted(c for c in DEMO_EPISODE_COLUMNS if c not in eps.columns)
    partial = out.with_name(f"{out.name}.partial-{os.getpid()}")
    if out.exists() and not (out / "manifest.json").is_file():
        raise DatasetError(f"--out {out}: exists and is not a demo dataset; choose a new folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir()
    try:
        arrays = {
            "qpos": open_memmap(partial / "qpos.npy", "w+", np.float32, (n_total, 8)),
            "action": open_memmap(partial / "action.npy", "w+", np.float32, (n_total, 8)),
            "ext": open_memmap(partial / "ext.npy", "w+", np.uint8, (n_total, h, w, 3)),
            "wrist": open_memmap(partial / "wrist.npy", "w+", np.uint8, (n_total, h, w, 3)),
            "mel": open_memmap(partial / "mel.npy", "w+", np.float32, (n_total, *mel_shape)),
        }
        if TARGET_KEY in feats:
            if [int(v) for v in feats[TARGET_KEY].get("shape", [])] != [3]:
                raise DatasetError(f"{root}: feature {TARGET_KEY!r} has shape {feats[TARGET_KEY].get('shape')} "
                                   "(expected [3])")
            arrays["target"] = open_memmap(partial / "target.npy", "w+", np.float32, (n_total, 3))
        # frames: read the data files, place each episode's rows contiguously in episode order
        keys = ["episode_index", "frame_index", state_key, action_key]
        if not no_tactile:
            keys.append(mel_key)
        if TARGET_KEY in feats:
            keys.append(TARGET_KEY)
        image_roles = [r for r, k in cams.items() if feats[k]["dtype"] == "image"]
        keys += [cams[r] for r in image_roles]
        starts = {int(e): int(s) for e, s in zip(eps["episode_index"], np.r_[0, np.cumsum(eps["length"])[:-1]])}
        lengths = {int(e): int(n) for e, n in zip(eps["episode_index"], eps["length"])}
        frame_idx: dict[int, np.ndarray] = {}
        seen = 0
        for table in _iter_episode_frames(root, _data_files(root), keys):
            ep_col = table.column("episode_index").to_numpy()
            fi = table.column("frame_index").to_numpy()
            for e in np.unique(ep_col):
                e = int(e)
                if e not in starts:
                    raise DatasetError(f"{root}: data has episode {e}, the episode table does not")
                sel = np.nonzero(ep_col == e)[0]
                order = sel[np.argsort(fi[sel], kind="stable")]
                sub = table.take(pa.array(order))
                n = sub.num_rows
                if n != lengths[e]:
                    raise DatasetError(f"{root}: episode {e} has {n} frames in the data, length {lengths[e]} in "
                                       "the episode table")
                dst = slice(starts[e], starts[e] + n)
                arrays["qpos"][dst] = _column_numpy(sub.column(state_key), [8], "float32")
                arrays["action"][dst] = _column_numpy(sub.column(action_key), [8], "float32")
                if not no_tactile:
                    arrays["mel"][dst] = _column_numpy(sub.column(mel_key), mel_shape, "float32")
                if "target" in arrays:
                    arrays["target"][dst] = _column_numpy(sub.column(TARGET_KEY), [3], "float32")
                for role in image_roles:
                    from PIL import Image

                    col = sub.column(cams[role]).combine_chunks()
                    for k, item in enumerate(col.to_pylist()):
                        raw = item.get("bytes") if isinstance(item, dict) else None
                        if raw is None:
                            raise DatasetError(f"{root}: {cams[role]} of episode {e} frame {k} has no embedded bytes")
                        arrays[role][starts[e] + k] = np.asarray(Image.open(io.BytesIO(raw)).convert("RGB"))
                frame_idx[e] = np.sort(fi[sel])
                seen += n
        if seen != n_total:
            raise DatasetError(f"{root}: the data holds {seen} frames, the episode table {n_total}")
        for role, key in cams.items():
            if feats[key]["dtype"] != "video":
                continue
            template = info.get("video_path") or "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
            reader = _VideoReader(root, key, template, int(fps))
            for row in eps.itertuples(index=False):
                e = int(row.episode_index)
                try:
                    chunk = int(eps.loc[eps["episode_index"] == e, f"videos/{key}/chunk_index"].iloc[0])
                    file = int(eps.loc[eps["episode_index"] == e, f"videos/{key}/file_index"].iloc[0])
                    t0 = float(eps.loc[eps["episode_index"] == e, f"videos/{key}/from_timestamp"].iloc[0])
                except KeyError as exc:
                    raise DatasetError(f"{root}: the episode table lacks {exc} for video {key}") from exc
                reader.add(chunk, file, t0, starts[e], frame_idx[e])
            reader.run(arrays[role])
            if on_progress:
                on_progress(1, 1, f"decoded {key}")
        rows = []
        for row in eps.to_dict(orient="records"):
            e = int(row["episode_index"])
            task_list = row.get("tasks")
            task = str(list(task_list)[0]) if task_list is not None and len(task_list) else task_of.get(0, "")
            rec: dict[str, Any] = {}
            for c in DEMO_EPISODE_COLUMNS:
                v = row.get(c)
                if c in ("object_x", "object_y", "object_z"):
                    rec[c] = float(v) if v is not None and not (isinstance(v, float) and math.isnan(v)) else 0.0
                elif c == "expert_success":
                    rec[c] = bool(v) if v is not None else True
                elif v is None or (isinstance(v, float) and math.isnan(v)):
                    rec[c] = {"segment_id": f"{root.name}/{e}", "episode_id": f"{root.name}-{e:06d}",
                              "split": "train"}.get(c, "unknown" if c in ("object_id", "content", "fill", "material",
                                                                            "rigidity") else "")
                else:
                    rec[c] = str(v)
            rec.update({"task": task, "n_steps": lengths[e], "first_step": starts[e]})
            rows.append(rec)
        for arr in arrays.values():
            arr.flush()
        qpos = np.asarray(arrays["qpos"], np.float64)
        action = np.asarray(arrays["action"], np.float64)
        xyz = np.array([[r["object_x"], r["object_y"], r["object_z"]] for r in rows], np.float64)

        def summary(x: np.ndarray) -> dict[str, list[float]]:
            return {"mean": x.mean(0).tolist(), "std": (x.std(0) + 1e-8).tolist(), "min": x.min(0).tolist(),
                    "max": x.max(0).tolist()}

        stats = {"qpos": summary(qpos), "action": summary(action), "object_xyz": summary(xyz)}
        pd.DataFrame(rows, columns=list(SEGMENT_COLUMNS)).to_parquet(partial / "segments.parquet", index=False)
        (partial / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
        manifest = {
            "format": FORMAT, "version": FORMAT_VERSION, "tasks": sorted({r["task"] for r in rows}),
            "n_segments": len(rows), "n_steps": n_total, "n_episodes": len({r["episode_id"] for r in rows}),
            "rate_hz": int(fps) if float(fps).is_integer() else float(fps), "image_size": [h, w],
            "n_mics": int(mel_shape[0]), "window_samples": WINDOW_SAMPLES,
            "arrays": {name: {"shape": list(a.shape), "dtype": str(a.dtype)} for name, a in arrays.items()},
            "sources": [{"path": str(root / "meta" / "info.json"), "sha256": _sha256(root / "meta" / "info.json")}],
            "imported_from": {"format": "lerobot", "codebase_version": version, "filled_columns": filled,
                              "tactile": not no_tactile, "cameras": cams},
        }
        (partial / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
        del arrays
        if out.exists():
            shutil.rmtree(out)
        os.replace(partial, out)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return {"lerobot": str(root), "out": str(out), "n_segments": len(rows), "n_steps": n_total,
            "tasks": manifest["tasks"], "filled_columns": filled, "tactile": not no_tactile}
