"""Record scripted-expert demonstrations as MCAP files in the toolkit's format.

One file per episode, ``DIR/<task>-<objects>-s<seed>-e<episode>.mcap``, written under a
``.partial`` name and renamed when complete; ``DIR/demos.json`` indexes them. Topics:

| topic | type | rate |
|---|---|---|
| ``/franka/joint_states`` | ``sensor_msgs/msg/JointState`` (7 joints [rad] + ``fr3_finger_joint1`` = half the gripper width [m]) | 15 Hz |
| ``/franka/joint_commands`` | ``sensor_msgs/msg/JointState`` (the step's action: joint targets + half the commanded width) | 15 Hz |
| ``/camera/ext/image/compressed``, ``/camera/wrist/image/compressed`` | ``sensor_msgs/msg/CompressedImage`` (JPEG) | 15 Hz |
| ``/tactile/audio`` + ``/tactile/audio_info`` | fingertip microphones, 1024 samples per message, 44.1 kHz | |
| ``/task/target`` | ``geometry_msgs/msg/PointStamped`` (the current target object's body centre, base frame) | 15 Hz |
| ``/task/strategy`` | ``std_msgs/msg/String`` (JSON: segment, object index, object id, strategy) | per segment |

The episode's clock starts at 0 ns at step 0 (``/tactile/audio_info`` is logged there too), so
the MCAP statistics' start is the first stamp. Metadata: ``tactilecli.trial`` (trial_id, driver
``scene-sim``, seed, placement JSON, ep_schedule ``[]``, format_version), ``tactilecli.trial_end``
(status ``complete``, the last stamp; an episode that fails leaves only its ``.partial``) and
``tactilecli.demo`` (task, objects set, image size, rate,
the objects with their facts, placement and exploration link, the segments, the expert's result).
"""

from __future__ import annotations

import io
import json
import os
from concurrent.futures import as_completed
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.errors import ConfigError, RecordingError
from tactilecli.jsonio import write_json
from tactilecli.progress import ProgressFn
from tactilecli.scenes.audio import SAMPLE_RATE
from tactilecli.scenes.env import make_env
from tactilecli.scenes.episode import StepRecord, run_expert
from tactilecli.scenes.sim import CONTROL_HZ
from tactilecli.scenes.tasks import expected_strategy, task_spec

__all__ = ["DEMO_FORMAT_VERSION", "JOINT_NAMES", "MAX_ACTION_NOISE_RAD", "record_demos", "record_episode"]

DEMO_FORMAT_VERSION = 1
JOINT_NAMES = tuple(f"fr3_joint{i}" for i in range(1, 8)) + ("fr3_finger_joint1",)
AUDIO_BLOCK = 1024
#: The largest ``action_noise_rad``: 0.1 rad on every joint moves the TCP by several centimetres
#: per step, past the grasp margins, so a larger value records failures rather than recoveries.
MAX_ACTION_NOISE_RAD = 0.1


def _jpeg(image: np.ndarray, quality: int) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="JPEG", quality=quality, optimize=False)
    return buf.getvalue()


def _t_ns(step: int) -> int:
    return int(round(step * 1e9 / CONTROL_HZ))


def episode_name(task: str, objects: str, seed: int, episode: int) -> str:
    return f"{task}-{objects}-s{seed}-e{episode:04d}"


def record_episode(task: str, out_dir: Path, *, objects: str, seed: int, episode: int,
                   image_size: tuple[int, int] = (96, 96), jpeg_quality: int = 90, n_mics: int = 2,
                   explorations: dict[str, str] | None = None, render: bool = True,
                   action_noise_rad: float = 0.0) -> dict[str, object]:
    """Run the expert for one episode and write its MCAP; returns the index entry. ``render=False``
    records black camera frames (for camera-free policies: rendering is most of an episode's cost).
    ``action_noise_rad`` > 0 executes the expert's joint targets with that Gaussian noise while
    ``/franka/joint_commands`` keeps the clean targets (:func:`run_expert`); the noise draws are
    seeded by the episode."""
    from tactilecli.recording import TOPICS, RecordingWriter
    from tactilecli.recording.metadata import FORMAT_VERSION

    name = episode_name(task, objects, seed, episode)
    final = out_dir / f"{name}.mcap"
    partial = out_dir / f"{name}.mcap.partial"
    ep_seed = int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])
    env = make_env(task, objects=objects, seed=ep_seed, image_size=image_size, n_mics=n_mics, mel=False, render=render)
    obs0 = env.reset()
    assert env.sim is not None
    sim = env.sim
    audio_buf: list[np.ndarray] = []
    audio_t0 = [0]
    segments_meta: list[dict[str, object]] = []
    try:
        with RecordingWriter(partial) as writer:
            writer.write_audio_info(SAMPLE_RATE, n_mics)
            last_segment = [-1]

            def write_step(rec: StepRecord) -> None:
                t = _t_ns(rec.step)
                q = rec.obs.qpos.astype(np.float64)
                writer.write_joint_state(t, JOINT_NAMES, [*q[:7], q[7] / 2.0])
                a = rec.action
                writer.write_message(*TOPICS["demo_commands"], t,
                                     {"name": list(JOINT_NAMES), "position": [*map(float, a[:7]), float(a[7]) / 2.0]})
                writer.write_image(TOPICS["demo_ext"][0], t, _jpeg(rec.obs.ext, jpeg_quality), frame_id="ext")
                writer.write_image(TOPICS["demo_wrist"][0], t, _jpeg(rec.obs.wrist, jpeg_quality),
                                   frame_id="wrist")
                writer.write_message(*TOPICS["demo_target"], t,
                                     {"point": {"x": float(rec.target_xyz[0]), "y": float(rec.target_xyz[1]),
                                                "z": float(rec.target_xyz[2])}})
                if rec.segment >= 0 and rec.segment != last_segment[0]:
                    last_segment[0] = rec.segment
                    i = rec.segment
                    spec = sim.specs[i]
                    writer.write_message(*TOPICS["demo_strategy"], t, {"data": json.dumps(
                        {"segment": i, "object_index": i, "object_id": spec.object_id,
                         "strategy": expected_strategy(task, spec)}, sort_keys=True)})
                if rec.audio is not None:
                    audio_buf.append(rec.audio)
                    stitched = np.concatenate(audio_buf, axis=0)
                    n_full = stitched.shape[0] // AUDIO_BLOCK * AUDIO_BLOCK
                    for k in range(0, n_full, AUDIO_BLOCK):
                        t_audio = int(round((audio_t0[0] + k) * 1e9 / SAMPLE_RATE))
                        writer.write_audio(t_audio, stitched[k:k + AUDIO_BLOCK])
                    audio_t0[0] += n_full
                    audio_buf[:] = [stitched[n_full:]] if stitched.shape[0] > n_full else []

            segments = run_expert(env, on_step=write_step, action_noise_rad=action_noise_rad, noise_seed=ep_seed)
            if audio_buf:
                rest = np.concatenate(audio_buf, axis=0)
                writer.write_audio(int(round(audio_t0[0] * 1e9 / SAMPLE_RATE)), rest)
            result = env.result()
            objects_meta = []
            for i, (spec, xyz, yaw) in enumerate(env.placements):
                objects_meta.append({
                    "index": i, "object_id": spec.object_id, "facts": spec.facts(),
                    "world": spec.source.metadata() if hasattr(spec.source, "metadata") else {},
                    "xyz": [round(float(v), 5) for v in xyz], "yaw": round(float(yaw), 5),
                    "expected_strategy": expected_strategy(task, spec),
                    "exploration": (explorations or {}).get(spec.object_id, ""),
                })
            for seg in segments:
                segments_meta.append({"index": seg.index, "object_index": seg.object_index, "strategy": seg.strategy,
                                      "first_step": seg.first_step, "n_steps": seg.n_steps,
                                      "start_ns": _t_ns(seg.first_step), "end_ns": _t_ns(seg.first_step + seg.n_steps)})
            placement = {"objects": [{"object_id": o["object_id"], "xyz": o["xyz"], "yaw": o["yaw"]} for o in objects_meta]}
            writer.add_metadata("tactilecli.trial", {
                "trial_id": name, "driver": "scene-sim", "seed": str(ep_seed),
                "placement": json.dumps(placement, sort_keys=True), "ep_schedule": "[]",
                "format_version": FORMAT_VERSION,
            })
            writer.add_metadata("tactilecli.demo", {
                "format_version": str(DEMO_FORMAT_VERSION), "task": task, "objects": objects, "episode": str(episode),
                "seed": str(seed), "rate_hz": str(CONTROL_HZ), "image_size": json.dumps(list(image_size)),
                "n_mics": str(n_mics), "n_steps": str(env.steps), "action_noise_rad": repr(float(action_noise_rad)),
                "objects_json": json.dumps(objects_meta, sort_keys=True),
                "segments_json": json.dumps(segments_meta, sort_keys=True),
                "result_json": json.dumps({"decision_success": result.decision_success,
                                           "overall_success": result.overall_success,
                                           "per_object": result.per_object}, sort_keys=True),
                "grasp_events_json": json.dumps(sim.grasp.history, sort_keys=True),
            })
            writer.add_metadata("tactilecli.trial_end", {"status": "complete",
                                                         "last_stamp_ns": str(writer.last_stamp_ns or 0)})
        os.replace(partial, final)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    finally:
        env.close()
    _ = obs0
    return {"path": final.name, "episode": episode, "n_steps": env.steps,
            "decision_success": result.decision_success, "overall_success": result.overall_success,
            "strategies": [s["strategy"] for s in segments_meta]}


def _worker(args: tuple[str, str, str, int, int, tuple[int, int], int, bool, float]) -> dict[str, object]:
    task, out, objects, seed, episode, image_size, n_mics, render, noise = args
    return record_episode(task, Path(out), objects=objects, seed=seed, episode=episode, image_size=image_size,
                          n_mics=n_mics, render=render, action_noise_rad=noise)


def record_demos(task: str, out: str | Path, *, episodes: int, objects: str = "seen", jobs: int = 1, seed: int = 0,
                 image_size: tuple[int, int] = (96, 96), n_mics: int = 2, render: bool = True,
                 action_noise_rad: float = 0.0, on_progress: ProgressFn | None = None) -> dict[str, object]:
    """Record ``episodes`` expert demonstrations of ``task`` into folder ``out``.

    Episode ``k`` depends only on (task, objects, seed, k, action_noise_rad): the same call gives
    the same files whatever ``jobs`` is. Returns the index also written to ``out/demos.json``.
    """
    task_spec(task)
    if objects not in ("seen", "unseen"):
        raise ConfigError(f"--objects {objects!r}: expected seen or unseen")
    if episodes < 1:
        raise ConfigError(f"--episodes {episodes}: expected at least 1")
    if jobs < 1:
        raise ConfigError(f"--jobs {jobs}: expected at least 1")
    if not 0.0 <= action_noise_rad <= MAX_ACTION_NOISE_RAD:
        raise ConfigError(f"--action-noise {action_noise_rad}: expected a joint-target noise std between 0 and "
                          f"{MAX_ACTION_NOISE_RAD} rad")
    if len(image_size) != 2 or min(image_size) < 16 or max(image_size) > 512:
        raise ConfigError(f"--image-size {image_size}: expected H W between 16 and 512")
    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"{out_dir}: exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecordingError(f"{out_dir}: cannot create the demonstration folder ({exc.strerror})") from exc
    size = (image_size[0], image_size[1])
    work = [(task, str(out_dir), objects, seed, k, size, n_mics, render, float(action_noise_rad))
            for k in range(episodes)]
    entries: list[dict[str, Any]] = []
    if on_progress:
        on_progress(0, episodes, "")
    if jobs == 1:
        for args in work:
            entries.append(_worker(args))
            if on_progress:
                on_progress(len(entries), episodes, f"ok {sum(bool(e['overall_success']) for e in entries)}")
    else:
        from tactilecli.parallel import worker_pool

        try:
            with worker_pool(jobs) as pool:  # on an error or Ctrl-C: cancels the rest, terminates workers
                futures = [pool.submit(_worker, args) for args in work]
                for fut in as_completed(futures):
                    entries.append(fut.result())
                    if on_progress:
                        on_progress(len(entries), episodes, f"ok {sum(bool(e['overall_success']) for e in entries)}")
        except BaseException:  # a worker killed mid-episode leaves its partial file
            for k in range(episodes):
                (out_dir / f"{episode_name(task, objects, seed, k)}.mcap.partial").unlink(missing_ok=True)
            raise
    entries.sort(key=lambda e: int(e["episode"]))
    index = {"format": "tactilecli-demos-index", "version": DEMO_FORMAT_VERSION, "task": task, "objects": objects,
             "seed": seed, "image_size": list(image_size), "rate_hz": CONTROL_HZ,
             "action_noise_rad": float(action_noise_rad), "episodes": entries,
             "expert_success": sum(bool(e["overall_success"]) for e in entries) / len(entries)}
    write_json(out_dir / "demos.json", index, sort_keys=True)
    return index
