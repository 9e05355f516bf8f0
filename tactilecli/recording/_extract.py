"""Generic extraction: rosbags message objects -> stream arrays, following a StreamSource.

Used for every message the fast path does not cover: ROS 1 bags, rosbag2 folders, and MCAP
topics whose type or field path is not one of the toolkit's fixed layouts.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import Any

import numpy as np

from tactilecli.errors import RecordingError, TopicMapError
from tactilecli.recording.topicmap import StreamSource
from tactilecli.recording.types import EpEvent

__all__ = ["audio", "audio_info", "ep_event_values", "ep_events", "joints", "vector"]

_NS = 1_000_000_000


def _get(obj: Any, path: str, topic: str) -> Any:
    if not path:
        return obj
    for part in path.split("."):
        if not hasattr(obj, part):
            fields = [f for f in getattr(obj, "__dataclass_fields__", {}) if f != "__msgtype__"]
            raise TopicMapError(
                f"topic {topic}: message has no field {part!r} (path {path!r}; fields there: {', '.join(fields)})"
            )
        obj = getattr(obj, part)
    return obj


def _stamp(*objs: Any, fallback: int) -> int:
    for o in objs:
        h = getattr(o, "header", None)
        if h is not None:
            t = int(h.stamp.sec) * _NS + int(h.stamp.nanosec)
            if t != 0:
                return t
    return fallback


def _floats(obj: Any, src: StreamSource, what: str) -> np.ndarray:
    try:
        return np.asarray(obj, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise TopicMapError(
            f"topic {src.topic} field {src.field or '<message>'}: expected {what}, got {type(obj).__name__}"
        ) from None


def _vec(v: Any) -> tuple[float, float, float]:
    return (float(v.x), float(v.y), float(v.z))


def vector(messages: Iterable[tuple[int, Any]], src: StreamSource, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Wrench (kind="wrench") or twist (kind="twist") -> stamps int64 [n], float64 [shape=(n, 6)]."""
    inner, (a, b) = ("wrench", ("force", "torque")) if kind == "wrench" else ("twist", ("linear", "angular"))
    stamps: list[int] = []
    rows: list[Any] = []
    for t, msg in messages:
        obj = _get(msg, src.field, src.topic)
        holder = obj
        if hasattr(obj, inner):
            obj = getattr(obj, inner)
        if hasattr(obj, a) and hasattr(obj, b):
            rows.append(_vec(getattr(obj, a)) + _vec(getattr(obj, b)))
        else:
            arr = _floats(obj, src, f"a {kind} ({a}/{b}) or 6 floats")
            if arr.shape[0] != 6:
                raise TopicMapError(
                    f"topic {src.topic} field {src.field or '<message>'}: expected a {kind} "
                    f"({a}/{b}) or 6 floats, got {type(obj).__name__} of {arr.shape[0]} values"
                )
            rows.append(arr)
        stamps.append(_stamp(holder, msg, fallback=t))
    return np.asarray(stamps, dtype=np.int64), np.asarray(rows, dtype=np.float64).reshape(-1, 6)


def joints(
    messages: Iterable[tuple[int, Any]], src: StreamSource
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """JointState (or plain q/dq/tau arrays) -> stamps, names, position, velocity, effort [n, j]."""
    stamps: list[int] = []
    cols: tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]] = ([], [], [])
    names: tuple[str, ...] | None = None
    for t, msg in messages:
        obj = _get(msg, src.field, src.topic)
        if src.position:
            arrays = [
                _floats(_get(obj, f, src.topic), src, f"an array of joint values in {f!r}") if f else None
                for f in (src.position, src.velocity, src.effort)
            ]
            nj = arrays[0].shape[0]  # type: ignore[union-attr]  # the position: src.position is set here
            if names is None:
                names = tuple(f"joint{i + 1}" for i in range(nj))
        else:
            if not hasattr(obj, "position"):
                raise TopicMapError(
                    f"topic {src.topic} field {src.field or '<message>'}: expected a sensor_msgs/JointState, "
                    f"got {type(obj).__name__}"
                )
            if names is None:
                names = tuple(str(n) for n in obj.name)
            arrays = [
                np.asarray(getattr(obj, f), dtype=np.float64).reshape(-1) for f in ("position", "velocity", "effort")
            ]
        nj = len(names)
        for k, arr in enumerate(arrays):
            cols[k].append(arr if arr is not None and arr.shape[0] == nj else np.full(nj, np.nan))
        stamps.append(_stamp(obj, msg, fallback=t))
    nj = len(names or ())
    out = [np.stack(c) if c else np.zeros((0, nj)) for c in cols]
    return np.asarray(stamps, dtype=np.int64), names or (), out[0], out[1], out[2]


def audio(messages: Iterable[tuple[int, Any]], src: StreamSource) -> tuple[np.ndarray, list[bytes]]:
    """AudioDataStamped / AudioData -> stamps int64 [n], raw S16LE bytes per message."""
    stamps: list[int] = []
    datas: list[bytes] = []
    for t, msg in messages:
        obj = _get(msg, src.field, src.topic)
        data_holder = getattr(obj, "audio", obj)
        if not hasattr(data_holder, "data"):
            raise TopicMapError(
                f"topic {src.topic}: expected audio_common_msgs/AudioDataStamped or AudioData, got {type(obj).__name__}"
            )
        datas.append(np.asarray(data_holder.data, dtype=np.uint8).tobytes())
        stamps.append(_stamp(obj, msg, fallback=t))
    return np.asarray(stamps, dtype=np.int64), datas


def audio_info(messages: Iterable[tuple[int, Any]], src: StreamSource) -> tuple[int, int, str] | None:
    """First AudioInfo -> (sample_rate, channels, sample_format)."""
    for _t, msg in messages:
        obj = _get(msg, src.field, src.topic)
        try:
            return int(obj.sample_rate), int(obj.channels), str(obj.sample_format)
        except AttributeError as exc:
            raise RecordingError(f"topic {src.topic}: expected audio_common_msgs/AudioInfo ({exc})") from exc
    return None


def ep_event_values(topic: str, raw: Iterable[tuple[int, str, str, int, str]]) -> list[EpEvent]:
    """(stamp, ep, kind, index, params_json) tuples -> EpEvent values (params parsed from JSON)."""
    out: list[EpEvent] = []
    for t_ns, ep, kind, index, params_json in raw:
        try:
            params = json.loads(params_json) if params_json else {}
        except json.JSONDecodeError as exc:
            raise RecordingError(f"topic {topic} at {t_ns} ns: EP event params are not a JSON object ({exc})") from exc
        if not isinstance(params, dict):
            raise RecordingError(f"topic {topic} at {t_ns} ns: EP event params are not a JSON object")
        out.append(EpEvent(t_ns=t_ns, ep=ep, kind=kind, index=index, params=params))
    return out


def ep_events(messages: Iterable[tuple[int, Any]], src: StreamSource) -> list[EpEvent]:
    """tactilecli_msgs/EpEvent messages -> EpEvent values (params parsed from JSON)."""
    raw = []
    for t, msg in messages:
        obj = _get(msg, src.field, src.topic)
        try:
            raw.append((_stamp(obj, fallback=t), str(obj.ep), str(obj.kind), int(obj.index), str(obj.params_json)))
        except AttributeError as exc:
            raise TopicMapError(f"topic {src.topic}: expected tactilecli_msgs/EpEvent ({exc})") from exc
    return ep_event_values(src.topic, raw)
