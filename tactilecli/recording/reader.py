"""read_recording: one recording (MCAP file, ROS 1 bag, rosbag2 folder) -> Recording.

MCAP files go through the toolkit's own scanner and the numpy fast path for fixed-layout
messages (see ``_scan`` and ``_decode``), with rosbags deserialisation for everything else.
ROS 1 bags and rosbag2 folders (sqlite3 or mcap storage) are read with rosbags' ``AnyReader``,
message definitions taken from the files themselves.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np

from tactilecli.errors import CorruptRecordingError, RecordingError, TopicMapError
from tactilecli.recording import _compiled, _decode, _extract
from tactilecli.recording._scan import Scan, scan_mcap
from tactilecli.recording.kinematics import ee_velocity
from tactilecli.recording.topicmap import StreamSource, TopicMap, load_topic_map
from tactilecli.recording.types import AudioChunks, EpEvent, JointSeries, Recording, TimeSeries

__all__ = ["Decoded", "detect_format", "iter_messages", "read_recording"]

_NS = 1_000_000_000
_PREFETCH_MESSAGES = 20_000  # below this, threads cost more than they save
WRENCH_COLUMNS = ("fx", "fy", "fz", "tx", "ty", "tz")
VELOCITY_COLUMNS = ("vx", "vy", "vz")

_FAST_TYPES = {
    "geometry_msgs/msg/WrenchStamped": "wrench",
    "geometry_msgs/msg/TwistStamped": "twist",
    "sensor_msgs/msg/JointState": "joints",
    "audio_common_msgs/msg/AudioDataStamped": "audio",
    "audio_common_msgs/msg/AudioInfo": "audio_info",
    "tactilecli_msgs/msg/EpEvent": "ep_event",
}


def detect_format(path: Path) -> str:
    """``"mcap"``, ``"rosbag1"`` or ``"rosbag2"`` (a folder with metadata.yaml)."""
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return "rosbag2"
        raise RecordingError(f"{path}: a folder without metadata.yaml (expected a rosbag2 folder)")
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    try:
        with path.open("rb") as f:
            head = f.read(13)
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read ({exc.strerror})") from exc
    if head.startswith(b"#ROSBAG V2.0"):
        return "rosbag1"
    return "mcap"


# --------------------------------------------------------------------------- sources


class Vector6(NamedTuple):
    """A WrenchStamped / TwistStamped stream: stamps int64 [n], values float64 [shape=(n, 6)]."""

    stamps: np.ndarray
    values: np.ndarray


class Joints(NamedTuple):
    """A JointState stream: stamps int64 [n], names, position / velocity / effort [shape=(n, j)]."""

    stamps: np.ndarray
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class AudioBytes(NamedTuple):
    """An AudioDataStamped stream: stamps int64 [n], byte counts int64 [n], all bytes uint8."""

    stamps: np.ndarray
    lengths: np.ndarray
    data: np.ndarray


class AudioInfo(NamedTuple):
    sample_rate: int
    channels: int
    sample_format: str


class Events(NamedTuple):
    """EpEvent messages as (stamp ns, ep, kind, index, params_json)."""

    items: list[tuple[int, str, str, int, str]]


#: What a source's fast path gives for one stream (None from ``fast``: read it message by message).
Decoded = Vector6 | Joints | AudioBytes | AudioInfo | Events


class _Source(Protocol):
    """One opened recording, as ``_assemble`` reads it."""

    name: str

    def topics(self) -> dict[str, tuple[str, int]]:
        """topic -> (message type, message count)."""
        ...

    def messages(self, topic: str) -> Iterator[tuple[int, Any]]:
        """(log time ns, decoded message) of every message on ``topic``, in file order."""
        ...

    def prefetch(self, jobs: list[tuple[StreamSource, str]]) -> None:
        """Start decoding these (source, role) streams ahead of :meth:`fast`."""
        ...

    def fast(self, src: StreamSource, role: str) -> Decoded | None:
        """The stream decoded whole into arrays, or None: read :meth:`messages` instead."""
        ...


def _empty(role: str) -> Decoded | None:
    """The fast path's result for a standard stream whose channel holds no message."""
    if role in ("wrench", "twist"):
        return Vector6(np.zeros(0, dtype=np.int64), np.zeros((0, 6)))
    if role == "joints":
        return Joints(np.zeros(0, dtype=np.int64), (), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)))
    if role == "audio":
        return AudioBytes(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, np.uint8))
    if role == "ep_event":
        return Events([])
    return None  # audio_info: nothing to read


def _wrap(role: str, raw: Any) -> Decoded | None:
    """A decoder's tuple (``_decode``) as the role's Decoded; None stays None (not decodable)."""
    if raw is None:
        return None
    if role in ("wrench", "twist"):
        return Vector6(*raw)
    if role == "joints":
        return Joints(*raw)
    if role == "audio":
        return AudioBytes(*raw)
    if role == "audio_info":
        return AudioInfo(*raw)
    return Events(raw)


class _McapSource:
    def __init__(self, scan: Scan) -> None:
        self.scan = scan
        self.name = str(scan.path)
        self.by_topic = {ch.topic: ch for ch in scan.channels.values()}
        self.generic = _decode.GenericDecoder(self.name, scan.channels, scan.messages)
        self._pending: dict[tuple[str, str], Any] = {}
        self._done: dict[tuple[str, str], Decoded] = {}

    def _count(self, cid: int) -> int:
        msgs = self.scan.messages.get(cid)
        return 0 if msgs is None else msgs.count

    def topics(self) -> dict[str, tuple[str, int]]:
        return {t: (ch.schema_name, self._count(ch.id)) for t, ch in self.by_topic.items()}

    def messages(self, topic: str) -> Iterator[tuple[int, Any]]:
        cid = self.by_topic[topic].id
        if cid not in self.scan.messages:
            return iter(())
        return self.generic.messages(cid)

    def prefetch(self, jobs: list[tuple[StreamSource, str]]) -> None:
        """Start the fast-path decodes of these (source, role) streams in two threads.

        numpy's gathers and copies release the GIL, so the stream decodes of a long trial
        overlap. Audio in a writable (decompression) buffer is not prefetched: its fast path
        compacts the bytes in place, overwriting the other records, so it runs alone, last; audio
        in the read-only file map is copied out and may overlap the rest. :meth:`fast` collects
        (and re-raises) results.
        """
        compiled = _compiled.enabled()  # the compiled audio decode copies out: it may overlap the rest
        if compiled and self.scan.located is not None:
            jobs = self._sweep(jobs)
        jobs = [(s, r) for s, r in jobs
                if s.topic in self.by_topic and not (r == "audio" and not compiled and self._in_place(s))]
        n = sum(self._count(self.by_topic[s.topic].id) for s, _r in jobs)
        if len(jobs) < 2 or n < _PREFETCH_MESSAGES or (os.cpu_count() or 1) < 2:
            return
        from concurrent.futures import ThreadPoolExecutor

        pool = ThreadPoolExecutor(max_workers=2)
        # Audio first: its copy is the longest job, the other streams fill the second thread.
        for s, role in sorted(jobs, key=lambda j: j[1] != "audio"):
            self._pending[(s.topic, role)] = pool.submit(self._fast, s, role, False)
        pool.shutdown(wait=False)

    def _sweep(self, jobs: list[tuple[StreamSource, str]]) -> list[tuple[StreamSource, str]]:
        """One compiled sweep over every located message decodes all the standard streams at
        once; returns the jobs it left (a channel whose records do not all share a layout)."""
        assert self.scan.located is not None
        roles = {self.by_topic[s.topic].id: r for s, r in jobs
                 if s.topic in self.by_topic and r in ("wrench", "twist", "joints", "audio") and self._applies(s, r)}
        n = sum(self._count(cid) for cid in roles)
        threads = 2 if n >= _PREFETCH_MESSAGES and (os.cpu_count() or 1) > 1 else 1
        done = _decode.decode_located(self.scan.located, self.scan.messages, roles, threads=threads)
        for s, r in jobs:
            ch = self.by_topic.get(s.topic)
            if ch is not None and ch.id in done and roles.get(ch.id) == r:
                got = _wrap(r, done[ch.id])
                assert got is not None
                self._done[(s.topic, r)] = got
        return [(s, r) for s, r in jobs if (s.topic, r) not in self._done]

    def _in_place(self, src: StreamSource) -> bool:
        """Whether this stream's records lie (partly) in a writable decompression buffer."""
        msgs = self.scan.messages.get(self.by_topic[src.topic].id)
        return msgs is None or any(buf.flags.writeable for buf, _o in msgs.parts)

    def _standard(self, src: StreamSource, role: str) -> bool:
        """Whether the fast path decodes this stream: a standard type, no field path, CDR."""
        ch = self.by_topic[src.topic]
        return not (src.field or src.position or _FAST_TYPES.get(ch.schema_name) != role
                    or ch.message_encoding != "cdr")

    def _applies(self, src: StreamSource, role: str) -> bool:
        """Whether the fast path decodes this stream and its channel holds messages."""
        return self._standard(src, role) and self.by_topic[src.topic].id in self.scan.messages

    def fast(self, src: StreamSource, role: str) -> Decoded | None:
        """The fast-path result for a standard type with no field path, else None."""
        key = (src.topic, role)
        if key in self._done and self._applies(src, role):
            return self._done.pop(key)
        pending = self._pending.pop(key, None)
        if pending is not None:
            return pending.result()
        if role == "audio":  # compacts in place: no prefetched decode may still be reading
            for fut in self._pending.values():
                fut.exception()
        return self._fast(src, role)

    def _fast(self, src: StreamSource, role: str, in_place: bool = True) -> Decoded | None:
        if not self._standard(src, role):
            return None
        cid = self.by_topic[src.topic].id
        if cid not in self.scan.messages:
            return _empty(role)
        g = self.generic
        if role in ("wrench", "twist"):
            fields = ("wrench", ("force", "torque")) if role == "wrench" else ("twist", ("linear", "angular"))
            return _wrap(role, _decode.decode_vector6(cid, g, fields))
        if role == "joints":
            return _wrap(role, _decode.decode_joint_state(cid, g))
        if role == "audio_info":
            return _wrap(role, _decode.decode_audio_info(cid, g))
        if role == "ep_event":
            return _wrap(role, _decode.decode_ep_events(cid, g))
        return _wrap(role, _decode.decode_audio(cid, g, in_place=in_place))


class _RosbagsSource:
    def __init__(self, path: Path) -> None:
        from rosbags.highlevel import AnyReader

        self.name = str(path)
        try:
            self.reader = AnyReader([path])
            self.reader.open()
        except Exception as exc:  # rosbags ReaderError / AnyReaderError and friends
            raise RecordingError(f"{path}: cannot open with rosbags ({type(exc).__name__}: {exc})") from exc
        self.conns: dict[str, list[Any]] = {}
        for c in self.reader.connections:
            self.conns.setdefault(c.topic, []).append(c)

    def close(self) -> None:
        try:
            self.reader.close()
        except Exception:  # closing a damaged bag must not mask the real error
            pass

    def topics(self) -> dict[str, tuple[str, int]]:
        return {t: (cs[0].msgtype, sum(c.msgcount for c in cs)) for t, cs in self.conns.items()}

    def messages(self, topic: str) -> Iterator[tuple[int, Any]]:
        try:
            for conn, t, raw in self.reader.messages(connections=self.conns[topic]):
                yield int(t), self.reader.deserialize(raw, conn.msgtype)
        except Exception as exc:  # rosbags raises ReaderError, SerdeError, struct.error on damage
            raise CorruptRecordingError(
                f"{self.name}: messages on {topic} do not decode ({type(exc).__name__}: {exc})"
            ) from exc

    def prefetch(self, jobs: list[tuple[StreamSource, str]]) -> None:
        pass  # rosbags decodes message by message, as :meth:`messages` is read

    def fast(self, src: StreamSource, role: str) -> Decoded | None:
        return None


# --------------------------------------------------------------------------- assembly


def _require(src: StreamSource | None, role: str, topics: dict[str, tuple[str, int]], name: str, tm: TopicMap) -> bool:
    if src is None:
        return False
    if src.topic in topics:
        return True
    if src.required:
        listing = ", ".join(f"{t} ({typ})" for t, (typ, _n) in sorted(topics.items())) or "none"
        raise TopicMapError(
            f"{name}: topic {src.topic} ({role}, topic map {tm.name!r}) is not in the recording; "
            f"topics there: {listing}"
        )
    return False


def _audio_format(source: _Source, tm: TopicMap, topics: dict[str, tuple[str, int]]) -> tuple[int, int]:
    """(sample rate, channels) of the audio: the topic map's, else the AudioInfo message's."""
    assert tm.audio is not None
    rate, channels = tm.sample_rate, tm.channels
    if tm.audio_info is not None and tm.audio_info.topic in topics and (rate is None or channels is None):
        got = source.fast(tm.audio_info, "audio_info")
        info = got if isinstance(got, AudioInfo) else _extract.audio_info(
            source.messages(tm.audio_info.topic), tm.audio_info)
        if info is not None:
            r, c, fmt = info
            if fmt.upper() not in ("S16LE", ""):
                raise RecordingError(
                    f"{source.name}: audio sample_format {fmt!r} on {tm.audio_info.topic}: expected S16LE"
                )
            rate = rate or r
            channels = channels or c
    if rate is None or channels is None or rate <= 0 or channels <= 0:
        raise RecordingError(
            f"{source.name}: audio on {tm.audio.topic} but no usable audio info "
            f"(sample_rate={rate}, channels={channels}); add {tm.audio_info.topic if tm.audio_info else 'an audio_info topic'} "
            "or set audio_info.sample_rate and audio_info.channels in a topic map"
        )
    return rate, channels


def _audio(source: _Source, tm: TopicMap, topics: dict[str, tuple[str, int]]) -> AudioChunks | None:
    if not _require(tm.audio, "audio", topics, source.name, tm):
        return None
    assert tm.audio is not None
    rate, channels = _audio_format(source, tm, topics)
    got = source.fast(tm.audio, "audio")
    if isinstance(got, AudioBytes):
        stamps, lengths, data = got
    else:
        stamps, datas = _extract.audio(source.messages(tm.audio.topic), tm.audio)
        lengths = np.array([len(d) for d in datas], dtype=np.int64)
        data = np.frombuffer(b"".join(datas), dtype=np.uint8)
    frame = 2 * channels
    bad = np.nonzero(lengths % frame)[0]
    if bad.shape[0]:
        raise CorruptRecordingError(
            f"{source.name}: audio message {int(bad[0])} on {tm.audio.topic} has {int(lengths[bad[0]])} bytes, "
            f"not a whole number of {channels}-channel S16LE frames"
        )
    samples = data.view("<i2").reshape(-1, channels)
    offsets = np.zeros(lengths.shape[0] + 1, dtype=np.int64)
    np.cumsum(lengths // frame, out=offsets[1:])
    return AudioChunks(
        sample_rate=int(rate), channels=int(channels), stamps_ns=stamps, offsets=offsets, samples=samples
    )


def _vector(source: _Source, src: StreamSource, kind: str) -> tuple[np.ndarray, np.ndarray]:
    got = source.fast(src, kind)
    if isinstance(got, Vector6):
        return got.stamps, got.values
    return _extract.vector(source.messages(src.topic), src, kind)


def _joints(source: _Source, src: StreamSource) -> JointSeries:
    got = source.fast(src, "joints")
    stamps, names, p, v, e = got if isinstance(got, Joints) else _extract.joints(source.messages(src.topic), src)
    return JointSeries(stamps_ns=stamps, names=names, position=p, velocity=v, effort=e)


def _check_series(role: str, stamps: np.ndarray, values: np.ndarray, warnings: list[str]) -> None:
    bad = int((~np.isfinite(values)).any(axis=1).sum()) if values.size else 0
    if bad:
        warnings.append(f"{role}: {bad} of {values.shape[0]} samples hold NaN or inf")
    back = int((np.diff(stamps) < 0).sum()) if stamps.shape[0] > 1 else 0
    if back:
        warnings.append(f"{role}: timestamps jump backwards {back} times")


def _prefetch(source: _Source, tm: TopicMap) -> None:
    jobs = [(s, role) for s, role in ((tm.audio, "audio"), (tm.wrench, "wrench"), (tm.joints, "joints"),
                                      (None if tm.velocity_from_joints else tm.velocity, "twist")) if s is not None]
    source.prefetch(jobs)


def _read_wrench(source: _Source, tm: TopicMap, topics: dict[str, tuple[str, int]],
                 warnings: list[str]) -> TimeSeries | None:
    if not _require(tm.wrench, "wrench", topics, source.name, tm):
        return None
    assert tm.wrench is not None
    stamps, vals = _vector(source, tm.wrench, "wrench")
    _check_series("wrench", stamps, vals, warnings)
    return TimeSeries(stamps, vals, WRENCH_COLUMNS)


def _read_joints(source: _Source, tm: TopicMap, topics: dict[str, tuple[str, int]]) -> JointSeries | None:
    """The joint states, where the map names them and the recording has them (or velocity needs them)."""
    needed = tm.velocity_from_joints
    if tm.joints is None or not (needed or tm.joints.topic in topics):
        return None
    src = tm.joints if not needed else StreamSource(**{**tm.joints.__dict__, "required": True})
    if not _require(src, "joints" if not needed else "joints (for end-effector velocity)", topics, source.name, tm):
        return None
    return _joints(source, tm.joints)


def _read_velocity(source: _Source, tm: TopicMap, topics: dict[str, tuple[str, int]], joints: JointSeries | None,
                   warnings: list[str]) -> TimeSeries | None:
    """End-effector velocity: Panda kinematics from the joints, or the map's twist topic."""
    if tm.velocity_from_joints:
        assert joints is not None
        if joints.position.shape[1] < 7:
            raise RecordingError(
                f"{source.name}: end-effector velocity from joints needs 7 arm joints on "
                f"{tm.joints.topic if tm.joints else '?'}, found {joints.position.shape[1]} ({', '.join(joints.names)})"
            )
        q, dq = joints.position[:, :7], joints.velocity[:, :7]
        vel = ee_velocity(q, dq)[:, :3] if q.shape[0] else np.zeros((0, 3))
        velocity = TimeSeries(joints.stamps_ns, vel, VELOCITY_COLUMNS)
    elif _require(tm.velocity, "velocity", topics, source.name, tm):
        assert tm.velocity is not None
        stamps, vals = _vector(source, tm.velocity, "twist")
        velocity = TimeSeries(stamps, vals[:, :3].copy(), VELOCITY_COLUMNS)
    else:
        return None
    _check_series("velocity", velocity.stamps_ns, velocity.values, warnings)
    return velocity


def _read_events(source: _Source, tm: TopicMap, topics: dict[str, tuple[str, int]]) -> tuple[EpEvent, ...]:
    if not _require(tm.ep_event, "ep_event", topics, source.name, tm):
        return ()
    assert tm.ep_event is not None
    got = source.fast(tm.ep_event, "ep_event")
    if isinstance(got, Events):
        return tuple(_extract.ep_event_values(tm.ep_event.topic, got.items))
    return tuple(_extract.ep_events(source.messages(tm.ep_event.topic), tm.ep_event))


def _read_images(source: _Source, topics: dict[str, tuple[str, int]]) -> dict[str, tuple[np.ndarray, list[bytes]]]:
    """Every CompressedImage topic: (header stamps int64 [n], the encoded frames)."""
    image_map: dict[str, tuple[np.ndarray, list[bytes]]] = {}
    for topic, (typ, _n) in topics.items():
        if typ in ("sensor_msgs/msg/CompressedImage", "sensor_msgs/CompressedImage"):
            st, frames = [], []
            for t, msg in source.messages(topic):
                st.append(_extract._stamp(msg, fallback=t))
                frames.append(np.asarray(msg.data, dtype=np.uint8).tobytes())
            image_map[topic] = (np.asarray(st, dtype=np.int64), frames)
    return image_map


def _span(streams: list[np.ndarray], audio: AudioChunks | None,
          log_span: Callable[[], tuple[int, int] | None]) -> tuple[int, int]:
    """(start, end) ns over the streams' stamps and the audio's (its last chunk's end included);
    the messages' log times where no stream has a sample."""
    spans = [s for s in streams if s.shape[0]]
    if audio is not None and audio.n_chunks:
        last = audio.stamps_ns[-1] + (audio.offsets[-1] - audio.offsets[-2]) * _NS // audio.sample_rate
        spans.append(np.array([audio.stamps_ns.min(), last]))
    if spans:
        return int(min(int(s.min()) for s in spans)), int(max(int(s.max()) for s in spans))
    got = log_span()
    return got if got is not None else (0, 0)


def _assemble(
    source: _Source,
    tm: TopicMap,
    path: Path,
    metadata: dict[str, dict[str, str]],
    warnings: list[str],
    images: bool,
    log_span: Callable[[], tuple[int, int] | None],
) -> Recording:
    topics = source.topics()
    tm = tm.resolve(topics)
    # Audio is decoded last: its fast path compacts the audio bytes inside the decompression
    # buffer (no 40 MB copy), which overwrites the other records there.
    _require(tm.audio, "audio", topics, source.name, tm)
    _prefetch(source, tm)
    wrench = _read_wrench(source, tm, topics, warnings)
    joints = _read_joints(source, tm, topics)
    velocity = _read_velocity(source, tm, topics, joints, warnings)
    events = _read_events(source, tm, topics)
    image_map = _read_images(source, topics) if images else {}
    audio = _audio(source, tm, topics)
    streams = [s.stamps_ns for s in (wrench, velocity, joints) if s is not None]
    start, end = _span(streams, audio, log_span)
    return Recording(
        path=path,
        audio=audio,
        wrench=wrench,
        velocity=velocity,
        joints=joints,
        events=events,
        metadata=metadata,
        start_ns=start,
        end_ns=end,
        warnings=tuple(warnings),
        images=image_map,
        wrench_topic=tm.wrench.topic if wrench is not None and tm.wrench is not None else "",
    )


def _truncation_warning(scan: Scan) -> str:
    got = _log_span(scan)
    span = 0.0 if got is None else (got[1] - got[0]) / _NS
    return f"recovered {span:.1f} s of messages up to offset {scan.last_good_offset}; file cut at byte {scan.size}"


def _log_span(scan: Scan) -> tuple[int, int] | None:
    """(first, last) log time over the streams (channels with more than one message)."""
    lo = hi = None
    for msgs in scan.messages.values():
        t = _decode.log_times(msgs)
        if t.shape[0] > 1:  # streams only: a one-off record (AudioInfo) may carry log time 0
            lo = int(t.min()) if lo is None else min(lo, int(t.min()))
            hi = int(t.max()) if hi is None else max(hi, int(t.max()))
    return None if lo is None or hi is None else (lo, hi)


def read_recording(
    path: str | Path, topic_map: str | Path | TopicMap | None = None, *, images: bool = False
) -> Recording:
    """Read one recording; ``topic_map`` as in :func:`load_topic_map` (None = ``tactilecli``).

    Raises RecordingError (unreadable / not a recording), CorruptRecordingError (damaged bytes)
    or TopicMapError (a required topic missing; the message lists the topics present). A file cut
    short is read up to its last complete chunk, with a warning in ``Recording.warnings``.
    """
    path = Path(path)
    tm = load_topic_map(topic_map)
    fmt = detect_format(path)
    if fmt == "mcap":
        scan = scan_mcap(path)
        warnings: list[str] = []
        if not scan.complete:
            warnings.append(_truncation_warning(scan))
        try:
            return _assemble(_McapSource(scan), tm, path, scan.metadata, warnings, images, lambda: _log_span(scan))
        except (ValueError, IndexError, OverflowError, UnicodeDecodeError) as exc:
            raise CorruptRecordingError(f"{path}: message bytes do not decode ({type(exc).__name__}: {exc})") from exc
    source = _RosbagsSource(path)
    try:
        return _assemble(source, tm, path, {}, [], images, lambda: None)
    finally:
        source.close()


def iter_messages(path: str | Path, topics: Iterable[str]) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time ns, message) of every message on ``topics`` that the recording holds:
    topic by topic in the order given, each topic's messages in file order, decoded (rosbags
    message objects) with the recording's own message definitions.

    Raises as :func:`read_recording` (a topic the recording lacks is skipped, not an error).
    """
    path = Path(path)
    if detect_format(path) == "mcap":
        scan = scan_mcap(path)
        try:
            yield from _topic_messages(_McapSource(scan), topics)
        except (ValueError, IndexError, OverflowError, UnicodeDecodeError) as exc:
            raise CorruptRecordingError(f"{path}: message bytes do not decode ({type(exc).__name__}: {exc})") from exc
        return
    source = _RosbagsSource(path)
    try:
        yield from _topic_messages(source, topics)
    finally:
        source.close()


def _topic_messages(source: _Source, topics: Iterable[str]) -> Iterator[tuple[str, int, Any]]:
    have = source.topics()
    for topic in topics:
        if topic in have:
            for t, msg in source.messages(topic):
                yield topic, t, msg
