"""RecordingWriter: the toolkit's MCAP writer (profile ``ros2``, ROS 2 CDR, ``ros2msg`` schemas).

The file is written chunk by chunk: a chunk closes when it spans ``chunk_seconds`` of log time
(or holds ``max_chunk_bytes``), and is then written with its message indexes and flushed to the
OS, so a recorder killed hard (SIGKILL) leaves every closed chunk readable. ``close()`` (also
called by ``__exit__`` on errors and KeyboardInterrupt) writes the summary section: schemas,
channels, statistics, chunk and metadata indexes, summary offsets, footer.

Time base: the recording starts at its first stamp. ``write_audio_info`` without ``t_ns`` is
held back and written at the log time of the first message that follows, so nothing is logged
before the first sensor stamp. A message logged at 0 ns in a recording whose stamps are not
zero-based (a forgotten ``t_ns``, which would put the start in 1970) is refused with a
:class:`~tactilecli.errors.RecordingError`.

Hot paths (audio, wrench, twist, joint states) pack a whole Message record with one precompiled
``struct`` call; a 223 s trial (~9.6k audio + ~67k 100 Hz messages) serialises in a fraction of
a second. Output is deterministic: same calls, same bytes.
"""

from __future__ import annotations

import json
import signal
import struct
import threading
import zlib
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO

import numpy as np

from tactilecli.errors import RecordingError
from tactilecli.recording import _cdr
from tactilecli.recording._generic import build_message
from tactilecli.recording._mcap import MAGIC, OP, pack_bytes32, pack_map_str, pack_record, pack_str
from tactilecli.recording.metadata import validate_metadata
from tactilecli.recording.msgdefs import schema_text, typestore
from tactilecli.recording.topics import TOPICS

__all__ = ["COMPRESSIONS", "RecordingWriter", "TOPICS"]

COMPRESSIONS = ("zstd", "lz4", "none")
LIBRARY = "tactilecli recording writer 1"
_MAX_T_NS = (2**31 - 1) * 1_000_000_000
_CHUNK_HEAD = struct.Struct("<QQQI")
_U64 = struct.Struct("<Q")
_NS = 1_000_000_000
_CDR_LE = _cdr.CDR_LE


class _Chunk:
    __slots__ = ("items", "size", "start", "end")

    def __init__(self) -> None:
        # (channel, log time, record) per message: one list append commits a message, so an
        # interrupt between two statements of _add cannot leave a record without its index entry
        self.items: list[tuple[int, int, bytes]] = []
        self.size = 0
        self.start = -1
        self.end = -1


_HELD = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the file moves between two consistent states (a chunk and
    its indexes, a metadata record and its index, the summary), then deliver the first one held
    to the handler that was installed. In another thread than the main one, signals cannot reach
    Python code there, so nothing is needed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum: int, frame: Any) -> None:
        held.append(signum)

    saved = {s: signal.signal(s, hold) for s in _HELD}
    try:
        yield
    finally:
        for s, h in saved.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        if held:
            first = held[0]
            handler = saved[signal.Signals(first)]
            if callable(handler):
                handler(first, None)
            elif h in (signal.SIG_DFL, None):
                signal.raise_signal(s)


class RecordingWriter:
    """Write one recording.

    Args:
        path: output ``.mcap`` file (parent folder must exist; an existing file is replaced).
        compression: ``"zstd"`` | ``"lz4"`` | ``"none"``.
        chunk_seconds: log time one chunk spans before it is closed and flushed [s].
        max_chunk_bytes: uncompressed size at which a chunk closes early [bytes].
        zstd_level: zstandard level (1 is fast and close in size on noisy audio).
    """

    def __init__(
        self,
        path: str | Path,
        compression: str = "zstd",
        chunk_seconds: float = 1.0,
        *,
        max_chunk_bytes: int = 8 * 1024 * 1024,
        zstd_level: int = 1,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise RecordingError(f"compression {compression!r}: expected one of {', '.join(COMPRESSIONS)}")
        if not chunk_seconds > 0:
            raise RecordingError(f"chunk_seconds {chunk_seconds!r}: expected a positive number of seconds")
        self.path = Path(path)
        self.compression = compression
        self._chunk_ns = int(chunk_seconds * _NS)
        self._max_bytes = int(max_chunk_bytes)
        if compression == "zstd":
            import zstandard

            self._compress: Callable[[bytes], bytes] = zstandard.ZstdCompressor(level=zstd_level).compress
        elif compression == "lz4":
            import lz4.frame

            self._compress = lz4.frame.compress
        else:
            self._compress = bytes
        try:
            self._f: BinaryIO | None = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise RecordingError(f"{self.path}: cannot create recording ({exc.strerror})") from exc
        self._pos = 0
        self._crc = 0
        self._schemas: dict[str, tuple[int, bytes]] = {}  # type -> (id, record)
        self._channels: dict[str, tuple[int, str, bytes]] = {}  # topic -> (id, type, record)
        self._seq: dict[int, int] = {}
        self._counts: dict[int, int] = {}
        self._chunk = _Chunk()
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._t_min = -1
        self._t_max = -1
        self._n_messages = 0
        self._audio_info: tuple[int, int] | None = None
        self._pending_info: bytes | None = None  # AudioInfo payload waiting for the first stamp
        self._first_stamp: int | None = None  # log time of the first header-stamped message
        self._zero_unstamped: str | None = None  # topic of a header-less message logged at 0 before it
        self._closed = False
        self._crc_summary_from = -1
        self._role_cid: dict[str, int] = {}
        self._emit(MAGIC)
        self._emit(pack_record(OP.HEADER, pack_str("ros2") + pack_str(LIBRARY)))

    # ---------------------------------------------------------------- context manager

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # ---------------------------------------------------------------- low level

    def _emit(self, data: bytes) -> None:
        assert self._f is not None
        self._f.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def _check_open(self) -> None:
        if self._closed:
            raise RecordingError(f"{self.path}: recording is already closed")

    def _channel(self, topic: str, msgtype: str, msgdef: str | None = None) -> int:
        found = self._channels.get(topic)
        if found is not None:
            if found[1] != msgtype:
                raise RecordingError(f"topic {topic}: already has type {found[1]}, cannot write {msgtype}")
            return found[0]
        self._check_open()
        with _signals_held():  # a schema or channel record is written with its table entry
            return self._new_channel(topic, msgtype, msgdef)

    def _new_channel(self, topic: str, msgtype: str, msgdef: str | None) -> int:
        schema = self._schemas.get(msgtype)
        if schema is None:
            if msgdef is None:
                try:
                    msgdef = schema_text(msgtype)
                except KeyError:
                    raise RecordingError(
                        f"message type {msgtype!r}: unknown; pass msgdef= with its .msg definition"
                    ) from None
            sid = len(self._schemas) + 1
            body = struct.pack("<H", sid) + pack_str(msgtype) + pack_str("ros2msg") + pack_bytes32(msgdef.encode())
            record = pack_record(OP.SCHEMA, body)
            self._emit(record)
            schema = self._schemas[msgtype] = (sid, record)
        cid = len(self._channels)
        body = struct.pack("<HH", cid, schema[0]) + pack_str(topic) + pack_str("cdr") + pack_map_str({})
        record = pack_record(OP.CHANNEL, body)
        self._emit(record)
        self._channels[topic] = (cid, msgtype, record)
        self._seq[cid] = 0
        self._counts[cid] = 0
        return cid

    def _next_seq(self, cid: int) -> int:
        s = self._seq[cid]
        self._seq[cid] = s + 1
        return s & 0xFFFFFFFF

    def _add(self, cid: int, t_ns: int, record: bytes) -> None:
        if self._pending_info is not None:
            self._flush_audio_info(t_ns)
        c = self._chunk
        start = c.start
        if c.items and (t_ns >= start + self._chunk_ns or t_ns < start - self._chunk_ns or c.size >= self._max_bytes):
            self._close_chunk()
            c = self._chunk
        c.items.append((cid, t_ns, record))  # the message is in the chunk from here on
        if c.start < 0 or t_ns < c.start:
            c.start = t_ns
        if t_ns > c.end:
            c.end = t_ns
        c.size += len(record)

    def _close_chunk(self) -> None:
        c = self._chunk
        if not c.items:
            return
        with _signals_held():
            self._write_chunk(c)
            self._chunk = _Chunk()

    def _write_chunk(self, c: _Chunk) -> None:
        cid_list, t_list, rec_list = zip(*c.items)
        records = b"".join(rec_list)
        times = np.array(t_list, dtype=np.uint64)
        c.start, c.end = int(times.min()), int(times.max())  # exact even if an interrupt cut _add
        lengths = np.fromiter(map(len, rec_list), dtype=np.uint64, count=len(rec_list))
        offsets_in = np.zeros(len(rec_list), dtype=np.uint64)
        np.cumsum(lengths[:-1], out=offsets_in[1:])
        compressed = self._compress(records)
        comp = "" if self.compression == "none" else self.compression
        body = (
            _CHUNK_HEAD.pack(c.start, c.end, len(records), zlib.crc32(records))
            + pack_str(comp)
            + _U64.pack(len(compressed))
            + compressed
        )
        chunk_start = self._pos
        self._emit(pack_record(OP.CHUNK, body))
        chunk_len = self._pos - chunk_start
        index_start = self._pos
        offsets: dict[int, int] = {}
        cids = np.array(cid_list, dtype=np.uint64)
        pairs_all = np.stack([times, offsets_in], axis=1)
        for cid in np.unique(cids).tolist():
            pairs = pairs_all[cids == cid]
            order = np.argsort(pairs[:, 0], kind="stable")
            entries = pairs[order].astype("<u8").tobytes()
            offsets[cid] = self._pos
            self._emit(pack_record(OP.MESSAGE_INDEX, struct.pack("<HI", cid, len(entries)) + entries))
            self._counts[cid] += pairs.shape[0]
        self._n_messages += len(rec_list)
        offs = b"".join(struct.pack("<HQ", k, v) for k, v in offsets.items())
        self._chunk_indexes.append(
            pack_record(
                OP.CHUNK_INDEX,
                struct.pack("<QQQQ", c.start, c.end, chunk_start, chunk_len)
                + struct.pack("<I", len(offs))
                + offs
                + _U64.pack(self._pos - index_start)
                + pack_str(comp)
                + struct.pack("<QQ", len(compressed), len(records)),
            )
        )
        self._t_min = c.start if self._t_min < 0 else min(self._t_min, c.start)
        self._t_max = max(self._t_max, c.end)
        assert self._f is not None
        self._f.flush()

    def _time(self, t_ns: Any) -> tuple[int, int, int]:
        t = int(t_ns)
        if t < 0 or t > _MAX_T_NS:
            raise RecordingError(f"timestamp {t_ns!r} ns: expected 0 <= t_ns <= {_MAX_T_NS} (int32 seconds)")
        sec, nsec = divmod(t, _NS)
        return t, sec, nsec

    def _stamp(self, t: int, topic: str) -> None:
        """Check a header-stamped message's time against the recording's time base.

        Called when ``t == 0`` or before the first stamp (the hot paths test that first).
        """
        first = self._first_stamp
        if first is None:
            self._first_stamp = t
            if t and self._zero_unstamped is not None:
                raise RecordingError(
                    f"{self._zero_unstamped}: logged at 0 ns, but the recording's first stamp is {t} ns "
                    "(pass t_ns=, or leave it out of write_audio_info to log at the first stamp)"
                )
        elif t == 0 and first:
            raise RecordingError(
                f"{topic}: log time 0 ns in a recording stamped from {first} ns (expected a stamp on the "
                "recording's clock)"
            )

    def _unstamped(self, t: int, topic: str) -> None:
        """Check a header-less message (AudioInfo, String, ...) logged at ``t``."""
        if t:
            return
        if self._first_stamp:
            raise RecordingError(
                f"{topic}: log time 0 ns in a recording stamped from {self._first_stamp} ns "
                "(pass t_ns= on the recording's clock)"
            )
        if self._first_stamp is None and self._zero_unstamped is None:
            self._zero_unstamped = topic

    def _flush_audio_info(self, t: int) -> None:
        payload, self._pending_info = self._pending_info, None
        assert payload is not None
        topic, msgtype = TOPICS["audio_info"]
        cid = self._channel(topic, msgtype)
        head = struct.pack("<BQHIQQ", OP.MESSAGE, 22 + len(payload), cid, self._next_seq(cid), t, t)
        self._add(cid, t, head + payload)

    @property
    def last_stamp_ns(self) -> int | None:
        """The latest log time written so far (None before the first message)."""
        last = max(self._t_max, max((t for _, t, _ in self._chunk.items), default=-1))
        return None if last < 0 else last

    def _role(self, role: str) -> int:
        cid = self._role_cid.get(role)
        if cid is None:
            topic, msgtype = TOPICS[role]
            cid = self._role_cid[role] = self._channel(topic, msgtype)
        elif self._closed:
            self._check_open()
        return cid

    # ---------------------------------------------------------------- public API

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """One MCAP metadata record (``tactilecli.object``, ``tactilecli.trial``, ...); str -> str."""
        self._check_open()
        bad = [k for k, v in data.items() if not isinstance(k, str) or not isinstance(v, str)]
        if bad:
            raise RecordingError(
                f"metadata {name!r} key {bad[0]!r}: expected str -> str (encode structured values as JSON strings)"
            )
        if name.startswith("tactilecli."):
            validate_metadata(name, data)
        with _signals_held():
            start = self._pos
            self._emit(pack_record(OP.METADATA, pack_str(name) + pack_map_str(data)))
            self._metadata_indexes.append(
                pack_record(OP.METADATA_INDEX, struct.pack("<QQ", start, self._pos - start) + pack_str(name))
            )
            assert self._f is not None
            self._f.flush()

    def write_audio_info(
        self,
        sample_rate: int,
        channels: int,
        *,
        t_ns: int | None = None,
        sample_format: str = "S16LE",
        coding_format: str = "wave",
    ) -> None:
        """``/tactile/audio_info`` (audio_common_msgs/msg/AudioInfo), once per recording.

        ``t_ns`` None: logged at the first message written after it (the recording's first stamp).
        """
        if not (isinstance(sample_rate, (int, np.integer)) and 0 < sample_rate < 2**32):
            raise RecordingError(f"audio sample_rate {sample_rate!r}: expected a positive integer [Hz]")
        if not (isinstance(channels, (int, np.integer)) and 0 < channels < 256):
            raise RecordingError(f"audio channels {channels!r}: expected an integer 1..255")
        self._check_open()
        payload = (
            _cdr.CdrBuilder()
            .u8(int(channels))
            .u32(int(sample_rate))
            .string(sample_format)
            .u32(int(sample_rate) * int(channels) * 16)
            .string(coding_format)
            .payload()
        )
        self._audio_info = (int(sample_rate), int(channels))
        if t_ns is None:
            self._pending_info = payload
            return
        t, _, _ = self._time(t_ns)
        self._unstamped(t, TOPICS["audio_info"][0])
        self._write_payload(TOPICS["audio_info"][0], TOPICS["audio_info"][1], t, payload)

    def write_audio(self, t_ns: int, samples: np.ndarray, *, frame_id: str = "contact_mic") -> None:
        """One AudioDataStamped. samples: int16 [shape=(n, channels)], t_ns = first sample time."""
        arr = np.asarray(samples)
        if arr.dtype != np.int16:
            raise RecordingError(f"audio samples dtype {arr.dtype}: expected int16 (S16LE)")
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2:
            raise RecordingError(f"audio samples shape {arr.shape}: expected (n, channels)")
        if self._audio_info is not None and arr.shape[1] != self._audio_info[1]:
            raise RecordingError(
                f"audio samples shape {arr.shape}: expected {self._audio_info[1]} channels (from write_audio_info)"
            )
        t, sec, nsec = self._time(t_ns)
        if t == 0 or self._first_stamp is None:
            self._stamp(t, TOPICS["audio"][0])
        cid = self._role("audio")
        data = arr.tobytes() if arr.dtype.byteorder in "<=|" else arr.astype("<i2").tobytes()
        st, _, frame = _cdr.audio_head_struct(frame_id)
        head = st.pack(
            5, st.size - 9 + len(data), cid, self._next_seq(cid), t, t, _CDR_LE, sec, nsec, len(frame), frame, len(data)
        )
        self._add(cid, t, head + data)

    def _write_vector6(self, role: str, t_ns: int, a: Sequence[float], b: Sequence[float], frame_id: str) -> None:
        t, sec, nsec = self._time(t_ns)
        if t == 0 or self._first_stamp is None:
            self._stamp(t, TOPICS[role][0])
        cid = self._role(role)
        st, length, frame = _cdr.vector6_struct(frame_id)
        seq = self._seq[cid]
        self._seq[cid] = seq + 1
        try:
            record = st.pack(
                5,
                length,
                cid,
                seq & 0xFFFFFFFF,
                t,
                t,
                _CDR_LE,
                sec,
                nsec,
                len(frame),
                frame,
                a[0],
                a[1],
                a[2],
                b[0],
                b[1],
                b[2],
            )
        except (struct.error, IndexError, TypeError) as exc:
            raise RecordingError(f"{TOPICS[role][0]} at t={t} ns: expected two 3-vectors of floats ({exc})") from exc
        self._add(cid, t, record)

    def write_wrench(
        self, t_ns: int, force: Sequence[float], torque: Sequence[float], *, frame_id: str = "base"
    ) -> None:
        """``/franka/ee_wrench`` WrenchStamped: force [N], torque [N m], base frame."""
        self._write_vector6("wrench", t_ns, force, torque, frame_id)

    def write_wrench_k(
        self, t_ns: int, force: Sequence[float], torque: Sequence[float], *, frame_id: str = "fr3_K"
    ) -> None:
        """``/franka/ee_wrench_k`` WrenchStamped: the same estimate in the stiffness frame K (the
        TCP), as libfranka's ``K_F_ext_hat_K``: force [N], torque [N m]."""
        self._write_vector6("wrench_k", t_ns, force, torque, frame_id)

    def write_twist(
        self, t_ns: int, linear: Sequence[float], angular: Sequence[float], *, frame_id: str = "base"
    ) -> None:
        """``/franka/ee_velocity`` TwistStamped: linear [m/s], angular [rad/s], base frame."""
        self._write_vector6("velocity", t_ns, linear, angular, frame_id)

    def _write_vector6_series(self, role: str, t_ns: Any, a: Any, b: Any, frame_id: str) -> None:
        t = np.asarray(t_ns, dtype=np.int64).reshape(-1)
        av = np.asarray(a, dtype=np.float64)
        bv = np.asarray(b, dtype=np.float64)
        n = t.shape[0]
        if av.shape != (n, 3) or bv.shape != (n, 3):
            raise RecordingError(
                f"{TOPICS[role][0]} series: expected arrays of shape ({n}, 3), got {av.shape} and {bv.shape}"
            )
        if n == 0:
            return
        cid, records = self.pack_vector6_series(role, t, av, bv, frame_id=frame_id)
        add = self._add
        for ti, record in zip(t.tolist(), records):
            add(cid, ti, record)

    def write_wrench_series(self, t_ns: Any, force: Any, torque: Any, *, frame_id: str = "base") -> None:
        """Many WrenchStamped at once. t_ns: int64 [n]; force, torque: float64 [shape=(n, 3)]."""
        self._write_vector6_series("wrench", t_ns, force, torque, frame_id)

    def write_twist_series(self, t_ns: Any, linear: Any, angular: Any, *, frame_id: str = "base") -> None:
        """Many TwistStamped at once. t_ns: int64 [n]; linear, angular: float64 [shape=(n, 3)]."""
        self._write_vector6_series("velocity", t_ns, linear, angular, frame_id)

    def write_audio_stream(self, t0_ns: int, samples: np.ndarray, sample_rate: int, *, chunk: int = 1024) -> None:
        """A continuous int16 stream [shape=(n, channels)] as ``chunk``-sample messages from ``t0_ns``.

        Message k is stamped ``t0_ns + round(k * chunk * 1e9 / sample_rate)``; a short tail is
        written as a shorter last message.
        """
        arr = np.asarray(samples)
        if arr.ndim == 1:
            arr = arr[:, None]
        if not (isinstance(sample_rate, (int, np.integer)) and sample_rate > 0):
            raise RecordingError(f"audio sample_rate {sample_rate!r}: expected a positive integer [Hz]")
        if chunk <= 0:
            raise RecordingError(f"audio chunk {chunk!r}: expected a positive number of samples")
        t0 = int(t0_ns)
        for k, start in enumerate(range(0, arr.shape[0], chunk)):
            self.write_audio(t0 + (k * chunk * _NS + sample_rate // 2) // sample_rate, arr[start : start + chunk])

    def write_joint_state(
        self,
        t_ns: int,
        names: Sequence[str],
        position: Sequence[float],
        velocity: Sequence[float] = (),
        effort: Sequence[float] = (),
        *,
        frame_id: str = "",
    ) -> None:
        """``/franka/joint_states`` JointState: position [rad | m], velocity [rad/s], effort [N m]."""
        t, sec, nsec = self._time(t_ns)
        if t == 0 or self._first_stamp is None:
            self._stamp(t, TOPICS["joints"][0])
        cid = self._role("joints")
        n = len(names)
        p = position.tolist() if isinstance(position, np.ndarray) else list(position)
        v = velocity.tolist() if isinstance(velocity, np.ndarray) else list(velocity)
        e = effort.tolist() if isinstance(effort, np.ndarray) else list(effort)
        if (len(p) != n and p) or (len(v) != n and v) or (len(e) != n and e):
            label, bad = next(
                (lb, x) for lb, x in (("position", p), ("velocity", v), ("effort", e)) if x and len(x) != n
            )
            raise RecordingError(
                f"{TOPICS['joints'][0]} at t={t} ns: {label} has {len(bad)} values, expected {n} (one per name) or none"
            )
        try:
            st, block, frame = _cdr.joint_state_struct(frame_id, tuple(names), len(p), len(v), len(e))
            record = st.pack(
                5,
                st.size - 9,
                cid,
                self._next_seq(cid),
                t,
                t,
                _CDR_LE,
                sec,
                nsec,
                len(frame),
                frame,
                block,
                len(p),
                *p,
                len(v),
                *v,
                len(e),
                *e,
            )
        except (struct.error, TypeError) as exc:
            raise RecordingError(f"{TOPICS['joints'][0]} at t={t} ns: expected float values ({exc})") from exc
        self._add(cid, t, record)

    # ---------------------------------------------------------------- packed series (hot path)
    # A publisher that knows a stretch of states in advance packs them in one go and adds the
    # records one by one (``add_record``) in its own order: same records, same bytes as the
    # per-message calls. Packing takes the sequence numbers of all n messages at once.

    def _series_stamps(self, role: str, t_ns: Any) -> np.ndarray:
        t = np.asarray(t_ns, dtype=np.int64).reshape(-1)
        if t.size:
            if t.min() < 0 or t.max() > _MAX_T_NS:
                raise RecordingError(f"{TOPICS[role][0]} series: timestamps must lie in 0..{_MAX_T_NS} ns")
            if self._first_stamp is None:
                self._stamp(int(t[0]), TOPICS[role][0])
            if self._first_stamp and not t.all():
                self._stamp(0, TOPICS[role][0])
        return t

    def _series_head(self, cid: int, t: np.ndarray, proto: bytes) -> np.ndarray:
        """n copies of the record ``proto`` with each one's sequence number and stamps set:
        uint8 [n, len(proto)]."""
        n = t.shape[0]
        view = np.empty((n, len(proto)), np.uint8)
        view[:] = np.frombuffer(proto, dtype=np.uint8)
        seq0 = self._seq[cid]
        self._seq[cid] = seq0 + n
        view[:, 11:15] = (
            (np.arange(seq0, seq0 + n, dtype=np.uint64) & 0xFFFFFFFF).astype("<u4").view(np.uint8).reshape(n, 4)
        )
        tb = t.astype("<u8").view(np.uint8).reshape(n, 8)
        view[:, 15:23] = tb
        view[:, 23:31] = tb
        sec, nsec = np.divmod(t, _NS)
        view[:, 35:39] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
        view[:, 39:43] = nsec.astype("<u4").view(np.uint8).reshape(n, 4)
        return view

    @staticmethod
    def _split(view: np.ndarray) -> list[bytes]:
        blob = view.tobytes()
        size = view.shape[1]
        return [blob[i : i + size] for i in range(0, len(blob), size)]

    def pack_vector6_series(
        self, role: str, t_ns: Any, a: Any, b: Any, *, frame_id: str = "base"
    ) -> tuple[int, list[bytes]]:
        """The Message records ``write_wrench`` / ``write_wrench_k`` / ``write_twist`` (``role``
        "wrench" | "wrench_k" | "velocity") would write for each stamp, for :meth:`add_record`.
        t_ns: int64 [n]; a, b: float64 [shape=(n, 3)]. Returns (channel id, records)."""
        t = self._series_stamps(role, t_ns)
        av = np.asarray(a, dtype=np.float64)
        bv = np.asarray(b, dtype=np.float64)
        n = t.shape[0]
        if av.shape != (n, 3) or bv.shape != (n, 3):
            raise RecordingError(
                f"{TOPICS[role][0]} series: expected arrays of shape ({n}, 3), got {av.shape} and {bv.shape}"
            )
        cid = self._role(role)
        st, length, frame = _cdr.vector6_struct(frame_id)
        view = self._series_head(cid, t, st.pack(5, length, cid, 0, 0, 0, _CDR_LE, 0, 0, len(frame), frame, 0, 0, 0,
                                                 0, 0, 0))
        view[:, st.size - 48 :] = np.c_[av, bv].astype("<f8").view(np.uint8).reshape(n, 48)
        return cid, self._split(view)

    def pack_joint_states(
        self, t_ns: Any, names: Sequence[str], position: Any, velocity: Any, effort: Any, *, frame_id: str = ""
    ) -> tuple[int, list[bytes]]:
        """The Message records ``write_joint_state`` would write for each stamp, for
        :meth:`add_record`. t_ns: int64 [n]; position, velocity, effort: float64
        [shape=(n, len(names))] each. Returns (channel id, records)."""
        t = self._series_stamps("joints", t_ns)
        n, j = t.shape[0], len(names)
        seqs = [np.asarray(x, dtype=np.float64) for x in (position, velocity, effort)]
        for label, x in zip(("position", "velocity", "effort"), seqs):
            if x.shape != (n, j):
                raise RecordingError(f"{TOPICS['joints'][0]} series: {label} has shape {x.shape}, expected ({n}, {j})")
        cid = self._role("joints")
        st, block, frame = _cdr.joint_state_struct(frame_id, tuple(names), j, j, j)
        head = (5, st.size - 9, cid, 0, 0, 0, _CDR_LE, 0, 0, len(frame), frame, block)
        zero = [0.0] * j
        proto = st.pack(*head, j, *zero, j, *zero, j, *zero)
        view = self._series_head(cid, t, proto)
        raw = np.frombuffer(proto, dtype=np.uint8)
        for k, x in enumerate(seqs if j else ()):
            # where sequence k's doubles lie: the bytes that change when its values are 1.0
            # (00 00 00 00 00 00 f0 3f), the first change being byte 6 of its first double
            one = [zero, zero, zero]
            one[k] = [1.0] * j
            marked = np.frombuffer(st.pack(*head, j, *one[0], j, *one[1], j, *one[2]), dtype=np.uint8)
            at = int(np.flatnonzero(marked != raw)[0]) - 6
            view[:, at : at + 8 * j] = x.astype("<f8").view(np.uint8).reshape(n, 8 * j)
        return cid, self._split(view)

    def has_roles(self, *roles: str) -> bool:
        """Whether the channels of these topic roles (``TOPICS`` keys) exist already; packing
        creates a missing one at once, ahead of where its first message would have created it."""
        return all(r in self._role_cid for r in roles)

    #: ``add_record(cid, t_ns, record)``: add one record from :meth:`pack_joint_states` /
    #: :meth:`pack_vector6_series` (channel ``cid``, log time ``t_ns``), in the order the
    #: messages are to appear; the writer's own ``_add`` (one call less on the hot path).
    add_record = _add

    def write_ep_event(self, t_ns: int, ep: str, kind: str, index: int, params: dict[str, Any] | None = None) -> None:
        """``/tactile/ep_event`` EpEvent: ``kind`` is ``"begin"`` or ``"end"``; params as JSON."""
        if kind not in ("begin", "end"):
            raise RecordingError(f"EP event kind {kind!r}: expected 'begin' or 'end'")
        if not (isinstance(index, (int, np.integer)) and 0 <= index < 2**32):
            raise RecordingError(f"EP event index {index!r}: expected a non-negative integer")
        try:
            params_json = json.dumps(params or {}, sort_keys=True, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise RecordingError(f"EP event {ep!r} params: expected JSON-serialisable finite values ({exc})") from exc
        t, _, _ = self._time(t_ns)
        if t == 0 or self._first_stamp is None:
            self._stamp(t, TOPICS["ep_event"][0])
        payload = _cdr.CdrBuilder().header(t, "").string(ep).string(kind).u32(int(index)).string(params_json).payload()
        self._write_payload(TOPICS["ep_event"][0], TOPICS["ep_event"][1], t, payload)

    def write_image(
        self, topic: str, t_ns: int, jpeg_bytes: bytes, *, frame_id: str = "camera", fmt: str = "jpeg"
    ) -> None:
        """sensor_msgs/msg/CompressedImage on ``topic`` (e.g. ``/camera/ext/image/compressed``)."""
        t, _, _ = self._time(t_ns)
        if t == 0 or self._first_stamp is None:
            self._stamp(t, topic)
        payload = _cdr.CdrBuilder().header(t, frame_id).string(fmt).u8_seq(bytes(jpeg_bytes)).payload()
        self._write_payload(topic, "sensor_msgs/msg/CompressedImage", t, payload)

    def write_message(
        self, topic: str, msgtype: str, t_ns: int, values: dict[str, Any], *, msgdef: str | None = None
    ) -> None:
        """Any message type, from a dict of its fields (nested dicts for sub-messages).

        A missing ``header`` is filled with stamp ``t_ns``; other missing fields take defaults.
        ``msgdef``: the type's .msg text, for types outside ROS 2 Humble and the toolkit's own.
        """
        t, sec, nsec = self._time(t_ns)
        store = typestore()
        if msgtype not in store.fielddefs:
            if msgdef is None:
                raise RecordingError(f"message type {msgtype!r}: unknown; pass msgdef= with its .msg definition")
            from rosbags.typesys import get_types_from_msg

            try:
                store.register(get_types_from_msg(msgdef, msgtype))
            except Exception as exc:  # rosbags raises several parse error types
                raise RecordingError(f"message type {msgtype!r}: bad msgdef ({exc})") from exc
        if msgdef is None:
            msgdef = schema_text(msgtype)
        values = dict(values)
        fields = dict(store.fielddefs[msgtype][1])
        if "header" in fields:
            if "header" not in values:
                values["header"] = {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": ""}
            if t == 0 or self._first_stamp is None:
                self._stamp(t, topic)
        else:
            self._unstamped(t, topic)
        msg = build_message(store, msgtype, values, where=topic)
        try:
            payload = bytes(store.serialize_cdr(msg, msgtype))
        except Exception as exc:
            raise RecordingError(f"{topic}: cannot serialise {msgtype} ({exc})") from exc
        self._write_payload(topic, msgtype, t, payload, msgdef)

    def _write_payload(self, topic: str, msgtype: str, t: int, payload: bytes, msgdef: str | None = None) -> None:
        cid = self._channel(topic, msgtype, msgdef)
        head = struct.pack("<BQHIQQ", OP.MESSAGE, 22 + len(payload), cid, self._next_seq(cid), t, t)
        self._add(cid, t, head + payload)

    def close(self) -> None:
        """Write the last chunk and the summary section; idempotent."""
        if self._closed:
            return
        try:
            if self._pending_info is not None and self._f is not None:  # no message followed it
                self._flush_audio_info(0)
        finally:
            self._closed = True
        try:
            with _signals_held():
                self._write_summary()
        finally:
            if self._f is not None:
                self._f.close()
                self._f = None

    def _write_summary(self) -> None:
        """The last chunk, DataEnd, the summary section and the footer."""
        self._close_chunk()
        self._emit(pack_record(OP.DATA_END, struct.pack("<I", self._crc)))
        summary_start = self._pos
        self._crc_summary_from = self._pos
        self._crc = 0
        groups: list[tuple[int, int, int]] = []

        def group(opcode: int, records: list[bytes]) -> None:
            if records:
                start = self._pos
                for r in records:
                    self._emit(r)
                groups.append((opcode, start, self._pos - start))

        group(OP.SCHEMA, [s[1] for s in sorted(self._schemas.values())])
        group(OP.CHANNEL, [c[2] for c in sorted(self._channels.values())])
        counts = b"".join(struct.pack("<HQ", cid, n) for cid, n in sorted(self._counts.items()))
        stats = (
            struct.pack(
                "<QHIIII",
                self._n_messages,
                len(self._schemas),
                len(self._channels),
                0,
                len(self._metadata_indexes),
                len(self._chunk_indexes),
            )
            + struct.pack("<QQ", max(self._t_min, 0), max(self._t_max, 0))
            + struct.pack("<I", len(counts))
            + counts
        )
        group(OP.STATISTICS, [pack_record(OP.STATISTICS, stats)])
        group(OP.CHUNK_INDEX, self._chunk_indexes)
        group(OP.METADATA_INDEX, self._metadata_indexes)
        offset_start = self._pos
        for opcode, start, length in groups:
            self._emit(pack_record(OP.SUMMARY_OFFSET, struct.pack("<BQQ", opcode, start, length)))
        # summary_crc covers the summary section up to and including the footer's offset fields.
        footer_head = struct.pack("<BQQQ", OP.FOOTER, 20, summary_start, offset_start)
        crc = zlib.crc32(footer_head, self._summary_crc(summary_start))
        self._emit(footer_head + struct.pack("<I", crc) + MAGIC)

    def _summary_crc(self, summary_start: int) -> int:
        # _emit has accumulated the CRC of everything written since it was reset at summary_start.
        assert self._crc_summary_from == summary_start
        return self._crc

    @property
    def closed(self) -> bool:
        return self._closed
