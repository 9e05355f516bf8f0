"""``ingest-demos``: demonstration MCAPs -> the policy's demonstration dataset.

Layout (docs/architecture.md, "Demonstration dataset")::

    DEMOSET/
      manifest.json      format "tactilecli-demos", version, tasks, n_segments, n_steps, rate_hz,
                         image_size [H, W], n_mics, arrays {name: {shape, dtype}}, sources
      segments.parquet   one row per (episode, target object)
      qpos.npy           float32 (S, 8)   7 joint positions (rad) + gripper width (m)
      action.npy         float32 (S, 8)   commanded joint targets (rad) + gripper width (m)
      ext.npy            uint8 (S, H, W, 3)
      wrist.npy          uint8 (S, H, W, 3)
      mel.npy            float32 (S, n_mics, 64, 139)  log-mel of the 1 s window ending at the step
      target.npy         float32 (S, 3)   the step's /task/target: the target object's body centre (m)
      stats.json         mean/std and min/max of qpos, action, object_xyz

Steps of one segment are contiguous rows in time order. The recorded ``fr3_finger_joint1``
position is half the gripper width (one finger's travel, as franka_ros publishes it); it is
doubled here. The 1 s window is 44 160 samples (138 hops of 320), which gives 139 centred
frames; samples before the episode start are zeros.

Arrays are streamed into memory-mapped ``.npy`` files in a ``DEMOSET.partial-<pid>`` folder
that is renamed when complete.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tactilecli.errors import DatasetError
from tactilecli.recording.topicmap import StreamSource, TopicMap
from tactilecli.recording.topics import TOPICS

__all__ = ["DEMO_ARRAYS", "FORMAT", "FORMAT_VERSION", "SEGMENT_COLUMNS", "ingest_demos", "load_demo_arrays",
           "open_demos"]

FORMAT = "tactilecli-demos"
FORMAT_VERSION = 1
WINDOW_SAMPLES = 138 * 320
MEL_FRAMES = 139
SEGMENT_COLUMNS = ("segment_id", "episode_id", "task", "split", "strategy", "object_id", "content", "fill",
                   "material", "rigidity", "object_x", "object_y", "object_z", "n_steps", "first_step",
                   "exploration", "expert_success")
DEMO_ARRAYS = ("qpos", "action", "ext", "wrist", "mel", "target")
ProgressFn = Callable[[int, "int | None", str], None]

_TOPICS = {
    "joints": TOPICS["joints"][0],
    "commands": TOPICS["demo_commands"][0],
    "ext": TOPICS["demo_ext"][0],
    "wrist": TOPICS["demo_wrist"][0],
    "target": TOPICS["demo_target"][0],
}
#: What read_recording takes from a demonstration: the audio (its rate and channels from the
#: AudioInfo message), the metadata and the camera frames; joints, commands and targets come
#: through iter_messages with their log times.
_DEMO_MAP = TopicMap(name="demonstration", audio=StreamSource(TOPICS["audio"][0], required=False),
                     audio_info=StreamSource(TOPICS["audio_info"][0], required=False))


def _expand(inputs: Sequence[str | os.PathLike[str]]) -> list[Path]:
    files: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = sorted(p.glob("*.mcap"))
            if not found:
                raise DatasetError(f"{p}: no .mcap demonstration files in this folder")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise DatasetError(f"{p}: no such file or folder")
    if not files:
        raise DatasetError("ingest-demos: no inputs given (expected demonstration .mcap files or folders)")
    return files


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class _Episode:
    """One demonstration file, decoded."""

    def __init__(self, path: Path) -> None:
        from tactilecli.recording import iter_messages, read_recording

        self.path = path
        rec = read_recording(path, _DEMO_MAP, images=True)
        self._read_metadata(rec.metadata)
        streams: dict[str, list[tuple[int, Any]]] = {k: [] for k in ("joints", "commands", "target")}
        by_topic = {_TOPICS[k]: k for k in streams}
        for topic, t, msg in iter_messages(path, [_TOPICS[k] for k in streams]):
            streams[by_topic[topic]].append((t, msg))
        self._jpeg = {role: rec.images.get(_TOPICS[role], (None, []))[1] for role in ("ext", "wrist")}
        n = len(streams["joints"])
        for role in ("commands", "ext", "wrist", "target"):
            got = len(self._jpeg[role]) if role in self._jpeg else len(streams[role])
            if got != n:
                raise DatasetError(f"{path}: {_TOPICS[role]} has {got} messages, expected {n} "
                                   f"(one per {_TOPICS['joints']} message)")
        if n == 0:
            raise DatasetError(f"{path}: no {_TOPICS['joints']} messages")
        self.stamps = np.array([t for t, _ in streams["joints"]], dtype=np.int64)
        self.qpos = np.array([m.position for _, m in streams["joints"]], dtype=np.float64)
        self.action = np.array([m.position for _, m in streams["commands"]], dtype=np.float64)
        if self.qpos.shape[1] != 8 or self.action.shape[1] != 8:
            raise DatasetError(f"{path}: joint states have {self.qpos.shape[1]} positions, expected 8 "
                               "(7 joints + fr3_finger_joint1)")
        self.qpos[:, 7] *= 2.0  # one finger's travel -> gripper width
        self.action[:, 7] *= 2.0
        self.target = np.array([[m.point.x, m.point.y, m.point.z] for _, m in streams["target"]])
        audio = rec.audio
        if audio is not None and audio.channels != self.n_mics:
            raise DatasetError(f"{path}: audio has {audio.channels} channels, the 'tactilecli.demo' metadata "
                               f"says n_mics {self.n_mics}")
        self.audio_t = audio.stamps_ns if audio is not None else np.zeros(0, np.int64)
        self.audio = audio.samples if audio is not None else np.zeros((0, self.n_mics), np.int16)
        self.sample_rate = audio.sample_rate if audio is not None else 0  # no audio: every window is silent

    def _read_metadata(self, meta: dict[str, dict[str, str]]) -> None:
        path = self.path
        if "tactilecli.demo" not in meta:
            raise DatasetError(f"{path}: no 'tactilecli.demo' metadata record; not a demonstration "
                               "(record with `tactilecli world demos`)")
        demo = meta["tactilecli.demo"]
        try:
            self.task = demo["task"]
            self.objects_set = demo["objects"]
            self.image_size = tuple(json.loads(demo["image_size"]))
            self.objects = json.loads(demo["objects_json"])
            self.segments = json.loads(demo["segments_json"])
            self.result = json.loads(demo["result_json"])
            self.n_mics = int(demo["n_mics"])
        except (KeyError, json.JSONDecodeError, ValueError) as exc:
            raise DatasetError(f"{path}: 'tactilecli.demo' metadata incomplete ({exc})") from exc
        self.trial_id = meta.get("tactilecli.trial", {}).get("trial_id", path.stem)

    def images(self, role: str, rows: slice, size: tuple[int, int]) -> np.ndarray:
        from PIL import Image

        out = []
        for raw in self._jpeg[role][rows]:
            img = np.asarray(Image.open(__import__("io").BytesIO(raw)).convert("RGB"))
            if img.shape[:2] != size:
                raise DatasetError(f"{self.path}: {_TOPICS[role]} image {img.shape[:2]}, expected {size}")
            out.append(img)
        return np.stack(out)

    def windows(self, rows: slice) -> np.ndarray:
        """int16 (k, n_mics, 44160): the 1 s of audio ending at each step's time."""
        t0 = int(self.audio_t[0]) if self.audio_t.size else 0
        ends = np.rint((self.stamps[rows] - t0) * self.sample_rate / 1e9).astype(np.int64)
        k = ends.size
        out = np.zeros((k, self.n_mics, WINDOW_SAMPLES), np.int16)
        total = self.audio.shape[0]
        for j, end in enumerate(ends):
            lo = end - WINDOW_SAMPLES
            a, b = max(lo, 0), min(end, total)
            if b > a:
                out[j, :, a - lo:b - lo] = self.audio[a:b].T
        return out


def _split(episode_id: str, objects_set: str) -> str:
    if objects_set == "unseen":
        return "unseen"
    digest = hashlib.sha256(episode_id.encode()).digest()
    return "val" if digest[0] % 5 == 0 else "train"


def ingest_demos(inputs: Sequence[str | os.PathLike[str]] | str | os.PathLike[str], out: str | os.PathLike[str], *,
                 on_progress: ProgressFn | None = None) -> dict[str, Any]:
    """Turn demonstration recordings (files or folders of ``.mcap``) into a demo dataset at ``out``."""
    from tactilecli.features.logmel import LogMel

    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    files = _expand(inputs)
    out = Path(out)
    if out.exists() and not (out / "manifest.json").is_file():
        raise DatasetError(f"{out}: exists and is not a demo dataset; choose a new --out folder")
    # First pass: decode every file (keeps the JPEG bytes, not the pixels) and count steps.
    episodes: list[_Episode] = []
    for k, path in enumerate(files):
        episodes.append(_Episode(path))
        if on_progress:
            on_progress(k, 2 * len(files), f"read {path.name}")
    size = episodes[0].image_size
    n_mics = episodes[0].n_mics
    for ep in episodes:
        if ep.image_size != size or ep.n_mics != n_mics:
            raise DatasetError(f"{ep.path}: image size {list(ep.image_size)} / {ep.n_mics} mics, expected "
                               f"{list(size)} / {n_mics} like {episodes[0].path.name}")
    rows: list[dict[str, Any]] = []
    step_rows = 0
    plan: list[tuple[_Episode, dict[str, Any], slice, int]] = []
    for ep in episodes:
        for seg in ep.segments:
            first, n = int(seg["first_step"]), int(seg["n_steps"])
            if n <= 0 or first + n > ep.stamps.size:
                raise DatasetError(f"{ep.path}: segment {seg['index']} spans steps {first}..{first + n}, "
                                   f"the file has {ep.stamps.size}")
            obj = ep.objects[int(seg["object_index"])]
            facts = obj["facts"]
            per = ep.result["per_object"][int(seg["object_index"])]
            xyz = ep.target[first]
            rows.append({
                "segment_id": f"{ep.trial_id}/{int(seg['index'])}", "episode_id": ep.trial_id, "task": ep.task,
                "split": _split(ep.trial_id, ep.objects_set), "strategy": seg["strategy"],
                "object_id": obj["object_id"], "content": facts["content"], "fill": facts["fill"],
                "material": facts["material"], "rigidity": facts["rigidity"],
                "object_x": float(xyz[0]), "object_y": float(xyz[1]), "object_z": float(xyz[2]),
                "n_steps": n, "first_step": step_rows, "exploration": obj.get("exploration", ""),
                "expert_success": bool(per["success"]),
            })
            plan.append((ep, seg, slice(first, first + n), step_rows))
            step_rows += n
    s_total = step_rows
    h, w = size
    partial = out.with_name(f"{out.name}.partial-{os.getpid()}")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    try:
        from numpy.lib.format import open_memmap

        arrays = {
            "qpos": open_memmap(partial / "qpos.npy", "w+", np.float32, (s_total, 8)),
            "action": open_memmap(partial / "action.npy", "w+", np.float32, (s_total, 8)),
            "ext": open_memmap(partial / "ext.npy", "w+", np.uint8, (s_total, h, w, 3)),
            "wrist": open_memmap(partial / "wrist.npy", "w+", np.uint8, (s_total, h, w, 3)),
            "mel": open_memmap(partial / "mel.npy", "w+", np.float32, (s_total, n_mics, 64, MEL_FRAMES)),
            "target": open_memmap(partial / "target.npy", "w+", np.float32, (s_total, 3)),
        }
        xyz_all = np.zeros((len(rows), 3))
        lm = LogMel()
        done_files: set[Path] = set()
        for k, (ep, seg, sl, at) in enumerate(plan):
            n = sl.stop - sl.start
            dst = slice(at, at + n)
            arrays["qpos"][dst] = ep.qpos[sl]
            arrays["action"][dst] = ep.action[sl]
            arrays["target"][dst] = ep.target[sl]
            arrays["ext"][dst] = ep.images("ext", sl, size)
            arrays["wrist"][dst] = ep.images("wrist", sl, size)
            for b in range(0, n, 32):
                sub = slice(sl.start + b, min(sl.stop, sl.start + b + 32))
                mel = lm(ep.windows(sub))
                if mel.shape[-1] != MEL_FRAMES:
                    raise DatasetError(f"log-mel front end gave {mel.shape[-1]} frames per 1 s window, expected {MEL_FRAMES}")
                arrays["mel"][at + b: at + b + (sub.stop - sub.start)] = mel
            xyz_all[k] = [rows[k]["object_x"], rows[k]["object_y"], rows[k]["object_z"]]
            if on_progress and ep.path not in done_files and seg is ep.segments[-1]:
                done_files.add(ep.path)
                on_progress(len(files) + len(done_files), 2 * len(files), f"ingested {ep.path.name}")
        for arr in arrays.values():
            arr.flush()
        qpos = np.asarray(arrays["qpos"], dtype=np.float64)
        action = np.asarray(arrays["action"], dtype=np.float64)

        def summary(x: np.ndarray) -> dict[str, list[float]]:
            return {"mean": x.mean(0).tolist(), "std": (x.std(0) + 1e-8).tolist(), "min": x.min(0).tolist(),
                    "max": x.max(0).tolist()}

        stats = {"qpos": summary(qpos), "action": summary(action), "object_xyz": summary(xyz_all)}
        table = pd.DataFrame(rows, columns=list(SEGMENT_COLUMNS))
        table.to_parquet(partial / "segments.parquet", index=False)
        (partial / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
        manifest = {
            "format": FORMAT, "version": FORMAT_VERSION, "tasks": sorted({ep.task for ep in episodes}),
            "n_segments": len(rows), "n_steps": s_total, "n_episodes": len(episodes), "rate_hz": 15,
            "image_size": [h, w], "n_mics": n_mics, "window_samples": WINDOW_SAMPLES,
            "arrays": {name: {"shape": list(arr.shape), "dtype": str(arr.dtype)} for name, arr in arrays.items()},
            "sources": [{"path": str(ep.path), "sha256": _sha256(ep.path)} for ep in episodes],
        }
        (partial / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
        del arrays
        if out.exists():
            shutil.rmtree(out)
        os.replace(partial, out)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return manifest


def open_demos(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Open a demo dataset read-only: ``{"manifest", "segments" (DataFrame), "stats", <array>: memmap}``."""
    path = Path(path)
    mpath = path / "manifest.json"
    if not mpath.is_file():
        raise DatasetError(f"{path}: no manifest.json; not a demo dataset (make one with `tactilecli ingest-demos`)")
    manifest = json.loads(mpath.read_text())
    if manifest.get("format") != FORMAT:
        raise DatasetError(f"{mpath}: format {manifest.get('format')!r}, expected {FORMAT!r}")
    out: dict[str, Any] = {"manifest": manifest, "segments": pd.read_parquet(path / "segments.parquet"),
                           "stats": json.loads((path / "stats.json").read_text())}
    out.update(load_demo_arrays(path))
    return out


def load_demo_arrays(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """The arrays of the demo dataset at ``path`` (:data:`DEMO_ARRAYS`), memory-mapped read-only.

    ``target`` only where the dataset has it (datasets ingested before the per-step target was
    kept lack it); any other array missing, or one that is not a readable ``.npy``, is a
    DatasetError.
    """
    path = Path(path)
    out: dict[str, np.ndarray] = {}
    for name in DEMO_ARRAYS:
        file = path / f"{name}.npy"
        if not file.is_file():
            if name == "target":
                continue
            raise DatasetError(f"{file}: missing (expected array {name} of a demonstration dataset)")
        try:
            out[name] = np.load(file, mmap_mode="r", allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise DatasetError(f"{file}: not a readable .npy array ({exc})") from exc
    return out
