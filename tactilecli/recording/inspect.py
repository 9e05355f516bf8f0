"""inspect_recording: what a recording holds, without decoding its messages.

Per topic: type, message count, rate, first/last log time and gaps (an interval more than
:data:`GAP_FACTOR` times the topic's median interval; none for the sparse event topics of
:data:`EVENT_TYPES`, whose intervals are irregular by nature). Plus duration, metadata records,
chunk count, whether the file is complete (a cut file is described up to its last chunk) and
how the capture ended (``trial_end``: the ``tactilecli.trial_end`` record, or a note that a
capture has none).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.errors import CorruptRecordingError, RecordingError
from tactilecli.recording import _decode
from tactilecli.recording._scan import scan_mcap
from tactilecli.recording.reader import _truncation_warning, detect_format

__all__ = ["EVENT_TYPES", "GAP_FACTOR", "NO_END_RECORD", "inspect_recording", "read_mcap_metadata", "trial_end"]

GAP_FACTOR = 2.0
#: Message types published on events, not at a rate: no gap statistics.
EVENT_TYPES = frozenset({"tactilecli_msgs/msg/EpEvent", "audio_common_msgs/msg/AudioInfo", "std_msgs/msg/String"})
#: What ``trial_end`` says of a capture (a ``tactilecli.trial`` record) without an end record.
NO_END_RECORD = "no end record: the capture did not finish"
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
    if msgtype in EVENT_TYPES:
        out["rate_hz"] = None
        out["gaps"] = None
        out["max_gap_s"] = None
    elif n > 2:
        d = np.diff(t)
        med = float(np.median(d))
        gaps = d > GAP_FACTOR * med if med > 0 else np.zeros_like(d, dtype=bool)
        out["gaps"] = int(gaps.sum())
        out["max_gap_s"] = float(d.max()) / _NS
    else:
        out["gaps"] = 0
        out["max_gap_s"] = None
    return out


def trial_end(metadata: dict[str, dict[str, str]]) -> dict[str, Any] | None:
    """How the capture ended: ``{"status", "last_stamp_ns", ...}`` from ``tactilecli.trial_end``.

    A recording with a ``tactilecli.trial`` record but no end record gives ``{"status": None,
    "note": NO_END_RECORD}`` (the capture was killed, or predates end records); a recording
    without ``tactilecli.trial`` (not a toolkit capture) gives None.
    """
    end = metadata.get("tactilecli.trial_end")
    if end is not None:
        doc: dict[str, Any] = dict(end)
        try:
            doc["last_stamp_ns"] = int(end.get("last_stamp_ns", ""))
        except ValueError:
            doc["last_stamp_ns"] = None
        return doc
    if "tactilecli.trial" in metadata:
        return {"status": None, "note": NO_END_RECORD}
    return None


def read_mcap_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The metadata records of an MCAP file, read without decompressing a chunk.

    Walks the file's top-level records, skipping chunks by their length; a cut file gives the
    records before the cut. Non-MCAP input gives ``{}``.
    """
    import struct

    from tactilecli.recording._mcap import MAGIC, OP

    out: dict[str, dict[str, str]] = {}
    try:
        with open(path, "rb") as f:
            if f.read(len(MAGIC)) != MAGIC:
                return out
            while True:
                head = f.read(9)
                if len(head) < 9:
                    break
                op, length = struct.unpack("<BQ", head)
                if op in (OP.DATA_END, OP.FOOTER):
                    break
                if op != OP.METADATA:
                    f.seek(length, 1)
                    continue
                body = f.read(length)
                if len(body) < length:
                    break
                pos = 0

                def text(body: bytes = body) -> str:  # this record's body, bound now
                    nonlocal pos
                    (n,) = struct.unpack_from("<I", body, pos)
                    pos += 4
                    value = body[pos : pos + n].decode("utf-8", "replace")
                    pos += n
                    return value

                name = text()
                (size,) = struct.unpack_from("<I", body, pos)
                pos += 4
                stop = pos + size
                record: dict[str, str] = {}
                while pos < stop:
                    k = text()
                    record[k] = text()
                out[name] = record
    except (OSError, struct.error):
        return out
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
            trial_end=trial_end(scan.metadata),
            warnings=warnings,
        )
    from rosbags.highlevel import AnyReader

    try:
        with AnyReader([path]) as reader:
            times: dict[str, list[int]] = {c.topic: [] for c in reader.connections}
            types = {c.topic: c.msgtype for c in reader.connections}
            for conn, t_ns, _raw in reader.messages():
                times[conn.topic].append(int(t_ns))
    except RecordingError:
        raise
    except Exception as exc:  # rosbags ReaderError and friends on damaged bags
        raise CorruptRecordingError(f"{path}: cannot read with rosbags ({type(exc).__name__}: {exc})") from exc
    topics = [_topic_stats(tp, types[tp], np.asarray(ts, dtype=np.int64)) for tp, ts in times.items()]
    size = sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) if path.is_dir() else path.stat().st_size
    return _summary(path, fmt, topics, size_bytes=size, complete=True, metadata={}, trial_end=None, warnings=[])
