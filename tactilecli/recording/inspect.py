"""inspect_recording: what a recording holds, without decoding its messages.

Per topic: type, message count, rate, first/last log time and gaps (an interval more than
:data:`GAP_FACTOR` times the topic's median interval). Plus duration, metadata records,
chunk count and whether the file is complete (a cut file is described up to its last chunk).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.errors import CorruptRecordingError, RecordingError
from tactilecli.recording import _decode
from tactilecli.recording._scan import scan_mcap
from tactilecli.recording.reader import _truncation_warning, detect_format

__all__ = ["GAP_FACTOR", "inspect_recording"]

GAP_FACTOR = 2.0
_NS = 1_000_000_000


def _topic_stats(topic: str, msgtype: str, t: np.ndarray) -> dict[str, Any]:
    t = np.sort(t.astype(np.int64))
    n = int(t.shape[0])
    out: dict[str, Any] = {"topic": topic, "type": msgtype, "count": n}
    if n == 0:
        out.update(first_ns=None, last_ns=None, first_s=None, last_s=None, rate_hz=None, gaps=0, max_gap_s=None)
        return out
    span = (int(t[-1]) - int(t[0])) / _NS
    out["first_ns"] = int(t[0])
    out["last_ns"] = int(t[-1])
    out["first_s"] = int(t[0]) / _NS
    out["last_s"] = int(t[-1]) / _NS
    out["rate_hz"] = round((n - 1) / span, 3) if n > 1 and span > 0 else None
    if n > 2:
        d = np.diff(t)
        med = float(np.median(d))
        gaps = d > GAP_FACTOR * med if med > 0 else np.zeros_like(d, dtype=bool)
        out["gaps"] = int(gaps.sum())
        out["max_gap_s"] = float(d.max()) / _NS
    else:
        out["gaps"] = 0
        out["max_gap_s"] = None
    return out


def _summary(path: Path, fmt: str, topics: list[dict[str, Any]], **extra: Any) -> dict[str, Any]:
    firsts = [t["first_ns"] for t in topics if t["first_ns"] is not None]
    lasts = [t["last_ns"] for t in topics if t["last_ns"] is not None]
    start = min(firsts) / _NS if firsts else None
    end = max(lasts) / _NS if lasts else None
    duration = (max(lasts) - min(firsts)) / _NS if firsts else 0.0
    return {
        "path": str(path),
        "format": fmt,
        "start_s": start,
        "end_s": end,
        "duration_s": duration,
        "message_count": sum(t["count"] for t in topics),
        "topics": sorted(topics, key=lambda t: t["topic"]),
        **extra,
    }


def inspect_recording(path: str | Path) -> dict[str, Any]:
    """A JSON-ready description of one recording (MCAP file, ROS 1 bag, rosbag2 folder)."""
    path = Path(path)
    fmt = detect_format(path)
    if fmt == "mcap":
        scan = scan_mcap(path)
        topics = []
        for ch in scan.channels.values():
            msgs = scan.messages.get(ch.id)
            t = _decode.log_times(msgs) if msgs is not None else np.zeros(0, dtype=np.int64)
            topics.append(_topic_stats(ch.topic, ch.schema_name, t))
        warnings = [] if scan.complete else [_truncation_warning(scan)]
        return _summary(
            path,
            "mcap",
            topics,
            size_bytes=scan.size,
            profile=scan.profile,
            library=scan.library,
            complete=scan.complete,
            chunk_count=scan.chunk_count,
            attachment_count=scan.attachments,
            metadata=scan.metadata,
            warnings=warnings,
        )
    from rosbags.highlevel import AnyReader

    try:
        with AnyReader([path]) as reader:
            times: dict[str, list[int]] = {c.topic: [] for c in reader.connections}
            types = {c.topic: c.msgtype for c in reader.connections}
            for conn, t, _raw in reader.messages():
                times[conn.topic].append(int(t))
    except RecordingError:
        raise
    except Exception as exc:  # rosbags ReaderError and friends on damaged bags
        raise CorruptRecordingError(f"{path}: cannot read with rosbags ({type(exc).__name__}: {exc})") from exc
    topics = [_topic_stats(tp, types[tp], np.asarray(ts, dtype=np.int64)) for tp, ts in times.items()]
    size = sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) if path.is_dir() else path.stat().st_size
    return _summary(path, fmt, topics, size_bytes=size, complete=True, metadata={}, warnings=[])
