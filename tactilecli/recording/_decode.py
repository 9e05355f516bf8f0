"""Decode one channel's CDR messages into arrays.

Fast path (fixed-layout types: WrenchStamped, TwistStamped, JointState with constant names,
AudioDataStamped): all records of a channel are gathered into one ``(n, record_length)`` uint8
array with numpy fancy indexing, and fields are read as strided views at offsets computed from
the first message's layout. Anything else (other types, varying layouts, big-endian CDR) goes
through rosbags' ``deserialize_cdr`` with types parsed from the recording's own schema.

Offsets into a Message record are ``_mcap.MSG``'s (from the record's opcode); offsets into a
stamped payload are ``_cdr.STAMPED``'s (from the payload's start).
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np

from tactilecli.errors import CorruptRecordingError, RecordingError
from tactilecli.recording import _compiled
from tactilecli.recording._cdr import STAMPED
from tactilecli.recording._mcap import MSG, RECORD_HEAD
from tactilecli.recording._scan import ChannelInfo, Messages

__all__ = [
    "GenericDecoder",
    "decode_audio",
    "decode_located",
    "decode_joint_state",
    "decode_vector6",
    "iter_payloads",
    "log_times",
]

_NS = 1_000_000_000
# Record offsets of a stamped message's fields (a Message record whose payload starts with a Header).
_PAYLOAD = MSG.PAYLOAD
_BODY = MSG.PAYLOAD + STAMPED.BODY
_KIND = MSG.PAYLOAD + STAMPED.KIND
_FRAME_ID_LEN = MSG.PAYLOAD + STAMPED.FRAME_ID_LEN
_FRAME_ID = MSG.PAYLOAD + STAMPED.FRAME_ID  # the fixed head ends here


def _rows(buf: np.ndarray, offs: np.ndarray, start: int, length: int) -> np.ndarray:
    """uint8 [shape=(n, length)]: bytes ``start .. start+length`` of each record at ``offs``.

    A sliding-window view of the buffer indexed by row copies n rows without building an
    (n, length) index array. Raises CorruptRecordingError if a row runs past the buffer.
    """
    n = buf.shape[0] - start - length + 1
    if offs.shape[0] and (n <= 0 or int(offs.max()) >= n or int(offs.min()) < 0):
        raise CorruptRecordingError(f"message record runs past its chunk ({length} bytes at +{start})")
    if not offs.shape[0]:
        return np.zeros((0, length), dtype=np.uint8)
    win = np.lib.stride_tricks.as_strided(buf[start:], shape=(n, length), strides=(1, 1), writeable=False)
    return win[offs]


def log_times(msgs: Messages) -> np.ndarray:
    """int64 [n] log times, in record order."""
    out = [_rows(buf, offs, MSG.LOG_TIME, 8).view("<u8").reshape(-1) for buf, offs in msgs.parts]
    return np.concatenate(out).astype(np.int64) if out else np.zeros(0, dtype=np.int64)


class _Gather:
    """Field-level gathers over all records of one channel (no full-record copies)."""

    def __init__(self, msgs: Messages) -> None:
        self.parts = msgs.parts
        self.n = msgs.count

    def col(self, start: int, length: int) -> np.ndarray:
        """uint8 [shape=(n, length)]: bytes ``start .. start+length`` of every record."""
        out = [_rows(buf, offs, start, length) for buf, offs in self.parts]
        if not out:
            return np.zeros((0, length), dtype=np.uint8)
        return np.concatenate(out) if len(out) > 1 else out[0]

    def fixed(self) -> tuple[int, int, np.ndarray] | None:
        """(record length, header frame_id length, header bytes (n, 16) at the payload) if every
        record has the same length, CDR_LE encapsulation and the same frame_id length; else None."""
        if self.n == 0:
            return None
        rows = self.col(MSG.LENGTH, _FRAME_ID - MSG.LENGTH)  # length .. frame_id length: one gather
        lens = np.ascontiguousarray(rows[:, :8]).view("<u8").reshape(-1)
        if (lens != lens[0]).any() or int(lens[0]) < MSG.MIN_LENGTH + STAMPED.FRAME_ID:
            return None
        head = rows[:, _PAYLOAD - MSG.LENGTH :]
        if (head[:, 0] != 0).any() or (head[:, STAMPED.KIND] != 1).any():
            return None
        strlen = _u32(head, STAMPED.FRAME_ID_LEN)
        if (strlen != strlen[0]).any():
            return None
        return int(lens[0]) + RECORD_HEAD, int(strlen[0]), head


def _head_stamps(head: np.ndarray) -> np.ndarray:
    """int64 ns from header bytes (n, 16) taken at the payload start."""
    sec = np.ascontiguousarray(head[:, STAMPED.SEC : STAMPED.SEC + 4]).view("<i4").reshape(-1).astype(np.int64)
    return sec * _NS + _u32(head, STAMPED.NANOSEC).astype(np.int64)


def iter_payloads(msgs: Messages) -> Iterator[tuple[int, memoryview]]:
    """(log_time, CDR payload) per message, in record order."""
    u64 = struct.Struct("<Q").unpack_from
    for buf, offs in msgs.parts:
        mv = buf.data
        for o in offs.tolist():
            length = u64(mv, o + MSG.LENGTH)[0]
            t = u64(mv, o + MSG.LOG_TIME)[0]
            yield int(t), mv[o + _PAYLOAD : o + RECORD_HEAD + length]


def _u32(rows: np.ndarray, at: int) -> np.ndarray:
    return np.ascontiguousarray(rows[:, at : at + 4]).view("<u4").reshape(-1)


def _align(pos: int, n: int) -> int:
    return pos + (-pos) % n


def _after_header(strlen: int, align: int) -> int:
    """Record offset of the first field after the Header (whose frame_id takes ``strlen`` bytes),
    aligned to ``align`` bytes relative to the CDR body."""
    return _BODY + _align(STAMPED.FRAME_ID - STAMPED.BODY + strlen, align)


def _first_strlen(buf: np.ndarray, o: int) -> int:
    """The frame_id length of the CDR_LE stamped record at ``o``, or -1 (not one, or cut)."""
    if o < 0 or o + _FRAME_ID > buf.shape[0] or buf[o + _PAYLOAD] != 0 or buf[o + _KIND] != 1:
        return -1
    return int(buf[o + _FRAME_ID_LEN : o + _FRAME_ID].view("<u4")[0])


def decode_vector6(
    cid: int, generic: GenericDecoder, fields: tuple[str, tuple[str, str]]
) -> tuple[np.ndarray, np.ndarray]:
    """WrenchStamped / TwistStamped -> (stamps int64 [n], values float64 [shape=(n, 6)])."""
    if _compiled.enabled():
        got = _vector6_compiled(generic.by_channel[cid])
        if got is not None:
            return got
    g = _Gather(generic.by_channel[cid])
    fixed = g.fixed()
    if fixed is not None:
        rec_len, strlen, head = fixed
        start = _after_header(strlen, 8)
        if rec_len == start + 48:
            vals = g.col(start, 48).view("<f8").reshape(-1, 6).astype(np.float64)
            return _head_stamps(head), vals
    stamp_rows: list[int] = []
    val_rows: list[tuple[float, ...]] = []
    for t, msg in generic.messages(cid):
        outer = getattr(msg, fields[0])
        a, b = getattr(outer, fields[1][0]), getattr(outer, fields[1][1])
        val_rows.append((a.x, a.y, a.z, b.x, b.y, b.z))
        stamp_rows.append(_header_stamp(msg, t))
    return np.asarray(stamp_rows, dtype=np.int64), np.asarray(val_rows, dtype=np.float64).reshape(-1, 6)


def _single(msgs: Messages) -> tuple[Any, np.ndarray, np.ndarray, int, int] | None:
    """(kernels, buffer, offsets, record length, frame_id length) for the compiled decoders:
    one part whose first record is a CDR_LE header record; else None."""
    if len(msgs.parts) != 1 or not msgs.parts[0][1].shape[0]:
        return None
    k = _compiled.kernels()
    buf, offs = msgs.parts[0]
    rec_len, strlen = k.fixed_head(buf, offs)
    return None if rec_len < 0 else (k, buf, offs, int(rec_len), int(strlen))


def _vector6_compiled(msgs: Messages) -> tuple[np.ndarray, np.ndarray] | None:
    """The fixed-layout decode of :func:`decode_vector6` in one compiled loop, or None."""
    got = _single(msgs)
    if got is None:
        return None
    k, buf, offs, rec_len, strlen = got
    start = _after_header(strlen, 8)
    if rec_len != start + 48:
        return None
    stamps = np.empty(offs.shape[0], dtype=np.int64)
    vals = np.empty((offs.shape[0], 6), dtype=np.float64)
    return (stamps, vals) if k.vector6(buf, offs, rec_len, strlen, start, stamps, vals) else None


def decode_located(located: tuple[np.ndarray, np.ndarray, np.ndarray], messages: dict[int, Messages],
                   roles: dict[int, str], *, threads: int = 1) -> dict[int, Any]:
    """Decode the channels ``roles`` ({cid: "wrench" | "twist" | "joints" | "audio"}) in one
    compiled sweep over every located message in file order (``threads`` sweeps over halves).

    Returns {cid: result} in the shape of :func:`decode_vector6`, :func:`decode_joint_state`,
    :func:`decode_audio`, for the channels whose every record has the first one's layout; the
    others are left to those functions (which fall back further to numpy or rosbags).
    """
    k = _compiled.kernels()
    from tactilecli.recording import _kernels as K

    buf, offs, cids = located
    rows, templates, slots = [], [], []
    n_i = n_f = t_len = 0
    for cid, role in roles.items():
        msgs = messages.get(cid)
        if msgs is None or len(msgs.parts) != 1 or msgs.parts[0][0] is not buf or not msgs.parts[0][1].shape[0]:
            continue
        first = msgs.parts[0][1]
        n = int(first.shape[0])
        p = np.zeros(K.N_PARAMS, dtype=np.int64)
        extra: Any = None
        if role == "audio":
            strlen = _first_strlen(buf, int(first[0]))
            if strlen < 0:
                continue
            p[K.KIND], p[K.STRLEN], p[K.START] = K.AUDIO, strlen, _after_header(strlen, 4)
        else:
            rec_len, strlen = (int(v) for v in k.fixed_head(buf, first))
            if rec_len < 0:
                continue
            p[K.REC_LEN], p[K.STRLEN] = rec_len, strlen
            if role in ("wrench", "twist"):
                start = _after_header(strlen, 8)
                if rec_len != start + 48:
                    continue
                p[K.KIND], p[K.START], p[K.OUT_F] = K.VEC6, start, n_f
                n_f += 6 * n
            else:
                o0 = int(first[0])
                if o0 + rec_len > buf.shape[0]:
                    continue
                row = buf[o0 : o0 + rec_len]
                try:
                    names, names_end, seqs = _joint_layout(row, rec_len, strlen)
                except _Layout:
                    continue
                lo = _FRAME_ID
                tpl = np.ascontiguousarray(row[lo:names_end])
                p[K.KIND], p[K.START], p[K.T_OFF], p[K.T_LEN] = K.JOINTS, lo, t_len, tpl.shape[0]
                templates.append(tpl)
                t_len += tpl.shape[0]
                p[K.OUT_F], p[K.N_MSG], p[K.WIDTH] = n_f, n, len(names)
                n_f += 3 * n * len(names)
                for c, (at, m, a) in enumerate(seqs):
                    p[K.COUNTS_AT + c], p[K.EXPECT + c], p[K.DATA_AT + c] = at, m, a
                extra = (tuple(names), seqs)
        p[K.OUT_I] = n_i
        n_i += n
        rows.append(p)
        slots.append((cid, role, n, extra))
    if not slots:
        return {}
    params = np.stack(rows)
    slot_of = np.full(1 << 16, -1, dtype=np.int64)
    for s_, (cid, _r, _n, _e) in enumerate(slots):
        slot_of[cid] = s_
    tpl_all = np.concatenate(templates) if templates else np.zeros(1, dtype=np.uint8)
    stamps = np.empty(n_i, dtype=np.int64)
    f8 = np.empty(max(n_f, 1), dtype=np.float64)
    lengths = np.zeros(n_i, dtype=np.int64)
    starts = np.zeros(n_i, dtype=np.int64)
    failed = np.zeros(len(slots), dtype=np.uint8)
    total = int(offs.shape[0])
    if threads > 1 and total > 1:
        from concurrent.futures import ThreadPoolExecutor

        h = total // 2
        before = np.bincount(cids[:h], minlength=1 << 16)
        cur0 = np.zeros(len(slots), dtype=np.int64)
        cur1 = np.array([before[cid] for cid, _r, _n, _e in slots], dtype=np.int64)
        with ThreadPoolExecutor(max_workers=2) as pool:
            futs = [pool.submit(k.decode_all, buf, offs, cids, a, b, slot_of, params, tpl_all, cur, failed,
                                stamps, f8, lengths, starts) for a, b, cur in ((0, h, cur0), (h, total, cur1))]
            for f in futs:
                f.result()
    else:
        k.decode_all(buf, offs, cids, 0, total, slot_of, params, tpl_all, np.zeros(len(slots), dtype=np.int64),
                     failed, stamps, f8, lengths, starts)
    out: dict[int, Any] = {}
    for s_, (cid, role, n, extra) in enumerate(slots):
        if failed[s_]:
            continue
        p = params[s_]
        i0, f0 = int(p[K.OUT_I]), int(p[K.OUT_F])
        st = stamps[i0 : i0 + n]
        if role in ("wrench", "twist"):
            out[cid] = (st, f8[f0 : f0 + 6 * n].reshape(n, 6))
        elif role == "joints":
            names, seqs = extra
            arr = f8[f0 : f0 + 3 * n * len(names)].reshape(3, n, len(names))
            for c, (_at, m, _a) in enumerate(seqs):
                if not m:
                    arr[c] = np.nan
            out[cid] = (st, names, arr[0], arr[1], arr[2])
        else:
            ln, sa = lengths[i0 : i0 + n], starts[i0 : i0 + n]
            out[cid] = (st, ln, _gather(buf, sa, ln, threads))
    return out


def _gather(buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, threads: int) -> np.ndarray:
    """The byte runs ``buf[s : s + n]`` end to end in a new array (compiled copies, in threads)."""
    k = _compiled.kernels()
    pos = np.zeros(lengths.shape[0] + 1, dtype=np.int64)
    np.cumsum(lengths, out=pos[1:])
    out = np.empty(int(pos[-1]), dtype=np.uint8)
    n = int(lengths.shape[0])
    if threads > 1 and n > 64:
        from concurrent.futures import ThreadPoolExecutor

        h = int(np.searchsorted(pos, pos[-1] // 2))  # halves by bytes
        with ThreadPoolExecutor(max_workers=2) as pool:
            for f in [pool.submit(k.gather, buf, starts, lengths, pos, out, a, b) for a, b in ((0, h), (h, n))]:
                f.result()
    else:
        k.gather(buf, starts, lengths, pos, out, 0, n)
    return out


def _header_stamp(msg: Any, fallback: int) -> int:
    h = getattr(msg, "header", None)
    if h is None:
        return fallback
    return int(h.stamp.sec) * _NS + int(h.stamp.nanosec)


def decode_audio(
    cid: int, generic: GenericDecoder, *, in_place: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """AudioDataStamped -> (stamps int64 [n], byte counts int64 [n], all data bytes uint8 [sum]).

    ``in_place=True`` lets the decoder compact the audio bytes inside a writable decompression
    buffer and return a view of it, instead of allocating a copy: it overwrites the other
    records there, so it must be the last decode of the scan.
    """
    msgs = generic.by_channel[cid]
    if not msgs.parts:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.uint8)
    if _compiled.enabled():
        got = _audio_compiled(msgs)
        if got is not None:
            return got
    first_buf, first_offs = msgs.parts[0]
    head = _rows(first_buf, first_offs[:1], 0, _FRAME_ID)[0] if first_offs.shape[0] else np.zeros(0, np.uint8)
    if head.shape[0] == _FRAME_ID and head[_PAYLOAD] == 0 and head[_KIND] == 1:
        strlen = int(head[_FRAME_ID_LEN:_FRAME_ID].view("<u4")[0])
        len_at = _after_header(strlen, 4)  # the data length field
        found = []
        for buf, offs in msgs.parts:
            heads = _rows(buf, offs, 0, len_at + 4)
            if (_u32(heads, _FRAME_ID_LEN) != strlen).any() or (heads[:, _KIND] != 1).any():
                break
            rec_len = np.ascontiguousarray(heads[:, MSG.LENGTH : MSG.LENGTH + 8]).view("<u8").reshape(-1).astype(np.int64)
            dlen = _u32(heads, len_at).astype(np.int64)
            if ((len_at + 4 + dlen) > rec_len + RECORD_HEAD).any():
                raise CorruptRecordingError("audio message: data length runs past its record")
            starts = offs + len_at + 4
            stamps_part = _head_stamps(heads[:, _PAYLOAD:_FRAME_ID])
            inside = starts + dlen <= buf.shape[0]
            if not inside.all():
                # A record cut by the end of the readable bytes (a recorder killed mid-write):
                # keep the complete messages before it, as the scan keeps complete chunks.
                keep = int(np.argmin(inside))
                starts, dlen, stamps_part = starts[:keep], dlen[:keep], stamps_part[:keep]
            found.append((buf, starts, dlen, stamps_part))
        else:
            stamps = np.concatenate([f[3] for f in found])
            lengths = np.concatenate([f[2] for f in found])
            monotone = len(found) == 1 and bool(
                (np.diff(found[0][1]) >= found[0][2][:-1]).all()  # increasing, non-overlapping runs
            )
            if in_place and monotone and found[0][0].flags.writeable:
                return stamps, lengths, _compact(found[0][0], found[0][1], found[0][2])
            pieces = []
            for buf, starts, dlen, _st in found:
                if dlen.shape[0] and (dlen == dlen[0]).all():
                    pieces.append(_rows(buf, starts - 0, 0, int(dlen[0])).reshape(-1))
                else:
                    pieces.extend(buf[s : s + n] for s, n in zip(starts.tolist(), dlen.tolist(), strict=True))
            data = np.concatenate(pieces) if len(pieces) != 1 else pieces[0]
            return stamps, lengths, data
    stamps_g, out = [], []
    for t, msg in generic.messages(cid):
        stamps_g.append(_header_stamp(msg, t))
        out.append(np.asarray(msg.audio.data, dtype=np.uint8).reshape(-1))
    lengths = np.array([o.shape[0] for o in out], dtype=np.int64)
    data = np.concatenate(out) if out else np.zeros(0, dtype=np.uint8)
    return np.asarray(stamps_g, dtype=np.int64), lengths, data


def _audio_compiled(msgs: Messages) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The fast path of :func:`decode_audio`: records checked in one compiled loop, the data
    then gathered by numpy into a new array; None where the numpy path must decide (several
    parts, another layout, damage)."""
    if len(msgs.parts) != 1 or not msgs.parts[0][1].shape[0]:
        return None
    buf, offs = msgs.parts[0]
    strlen = _first_strlen(buf, int(offs[0]))
    if strlen < 0:
        return None
    len_at = _after_header(strlen, 4)
    k = _compiled.kernels()
    lengths = np.empty(offs.shape[0], dtype=np.int64)
    stamps = np.empty(offs.shape[0], dtype=np.int64)
    if k.audio(buf, offs, strlen, len_at, lengths, stamps) < 0:
        return None
    starts = offs + (len_at + 4)
    if (lengths == lengths[0]).all():
        data = _rows(buf, starts, 0, int(lengths[0])).reshape(-1)
    else:
        data = np.concatenate([buf[s : s + n] for s, n in zip(starts.tolist(), lengths.tolist(), strict=True)])
    return stamps, lengths, data


def _compact(buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Move the byte runs ``buf[s:s+n]`` (increasing s, non-overlapping, each preceded by at
    least 8 bytes of its record) to be contiguous; return the view. Each write lands at or
    before its source, so nothing is overwritten before it is moved."""
    mv = buf.data
    if not starts.shape[0]:
        return buf[:0]
    # Start 8-byte aligned (the bytes just before the first run are its record's header).
    w = first = int(starts[0]) & ~7
    for s, n in zip(starts.tolist(), lengths.tolist(), strict=True):
        if s != w:
            mv[w : w + n] = mv[s : s + n]
        w += n
    return buf[first:w]


def _cdr_string(row: np.ndarray, pos: int) -> tuple[str, int]:
    n = int(row[pos : pos + 4].view("<u4")[0])
    raw = row[pos + 4 : pos + 4 + n].tobytes()
    return raw.rstrip(b"\x00").decode("utf-8", "replace"), pos + 4 + n


def decode_joint_state(
    cid: int, generic: GenericDecoder
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """JointState -> (stamps [n], names, position, velocity, effort float64 [shape=(n, n_joints)])."""
    if _compiled.enabled():
        got = _joints_compiled(generic.by_channel[cid])
        if got is not None:
            return got
    g = _Gather(generic.by_channel[cid])
    fixed = g.fixed()
    if fixed is not None:
        try:
            return _joint_fast(g, *fixed)
        except _Layout:
            pass
    stamps: list[int] = []
    names: tuple[str, ...] | None = None
    cols: tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]] = ([], [], [])
    for t, msg in generic.messages(cid):
        stamps.append(_header_stamp(msg, t))
        if names is None:
            names = tuple(msg.name)
        for k, attr in enumerate(("position", "velocity", "effort")):
            cols[k].append(np.asarray(getattr(msg, attr), dtype=np.float64))
    nj = len(names or ())
    arrays = []
    for c in cols:
        arrays.append(np.stack([v if v.shape[0] == nj else np.full(nj, np.nan) for v in c]) if c else np.zeros((0, nj)))
    return np.asarray(stamps, dtype=np.int64), names or (), arrays[0], arrays[1], arrays[2]


class _Layout(Exception):
    pass


def _joints_compiled(
    msgs: Messages,
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray, np.ndarray, np.ndarray] | None:
    """The fixed-layout decode of :func:`decode_joint_state` in one compiled loop, or None."""
    got = _single(msgs)
    if got is None:
        return None
    k, buf, offs, rec_len, strlen = got
    o0 = int(offs[0])
    if o0 + rec_len > buf.shape[0]:
        return None
    row = buf[o0 : o0 + rec_len]
    try:
        names, names_end, seqs = _joint_layout(row, rec_len, strlen)
    except _Layout:
        return None
    lo = _FRAME_ID
    n, count = offs.shape[0], len(names)
    out = np.empty((3, n, count), dtype=np.float64)
    stamps = np.empty(n, dtype=np.int64)
    ok = k.joints(
        buf, offs, rec_len, strlen, np.ascontiguousarray(row[lo:names_end]), lo,
        np.array([at for at, _m, _a in seqs], dtype=np.int64), np.array([m for _at, m, _a in seqs], dtype=np.int64),
        np.array([a for _at, _m, a in seqs], dtype=np.int64), stamps, out,
    )
    if not ok:
        return None
    for c, (_at, m, _a) in enumerate(seqs):
        if not m:
            out[c] = np.nan
    return stamps, tuple(names), out[0], out[1], out[2]


def _joint_layout(row: np.ndarray, rec_len: int, strlen: int) -> tuple[list[str], int, list[tuple[int, int, int]]]:
    """The first JointState record's layout: (names, end of the names, [(record offset of the
    sequence length, its value, record offset of the float64 data or -1)] for position,
    velocity, effort). Raises _Layout where the fixed-layout decode does not apply."""
    names, names_end = _joint_names(row, rec_len, strlen)
    return names, names_end, _joint_seqs(row, rec_len, names_end, len(names))


def _joint_names(row: np.ndarray, rec_len: int, strlen: int) -> tuple[list[str], int]:
    """(names, record offset where they end) of the JointState record ``row``; raises _Layout."""
    pos = _after_header(strlen, 4)
    if pos + 4 > rec_len:
        raise _Layout
    count = int(row[pos : pos + 4].view("<u4")[0])
    if count > 10_000:
        raise _Layout
    pos += 4
    names = []
    for _ in range(count):
        pos = _BODY + _align(pos - _BODY, 4)
        if pos + 4 > rec_len:
            raise _Layout
        name, pos = _cdr_string(row, pos)
        names.append(name)
    if pos > rec_len:
        raise _Layout
    return names, pos


def _joint_seqs(row: np.ndarray, rec_len: int, names_end: int, count: int) -> list[tuple[int, int, int]]:
    """[(record offset of the sequence length, its value, record offset of the float64 data or
    -1)] for position, velocity and effort, which follow the names; raises _Layout."""
    pos = names_end - _BODY  # CDR alignment is relative to the body
    seqs = []
    for _ in range(3):
        pos = _align(pos, 4)
        if _BODY + pos + 4 > rec_len:
            raise _Layout
        at = _BODY + pos
        n = int(row[at : at + 4].view("<u4")[0])
        pos += 4
        a = -1
        if n:
            pos = _align(pos, 8)
            a = _BODY + pos
            if a + 8 * n > rec_len or n != count:
                raise _Layout
            pos += 8 * n
        seqs.append((at, n, a))
    if _BODY + pos != rec_len:
        raise _Layout
    return seqs


def _joint_fast(
    g: _Gather, rec_len: int, strlen: int, head: np.ndarray
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    row = _rows(g.parts[0][0], g.parts[0][1][:1], 0, rec_len)[0]  # the first record, whole
    names, names_end = _joint_names(row, rec_len, strlen)
    lo = _FRAME_ID
    body = g.col(lo, rec_len - lo)  # every record after the CDR header: one gather, then views
    if not (body[:, : names_end - lo] == row[lo:names_end]).all():
        raise _Layout  # frame ids or names differ between messages: take the generic path
    arrays = []
    for at, n, a in _joint_seqs(row, rec_len, names_end, len(names)):
        if (_u32(body, at - lo) != n).any():
            raise _Layout
        if n:
            arrays.append(np.ascontiguousarray(body[:, a - lo : a - lo + 8 * n]).view("<f8").astype(np.float64))
        else:
            arrays.append(np.full((g.n, len(names)), np.nan))
    return _head_stamps(head), tuple(names), arrays[0], arrays[1], arrays[2]


class _CdrReader:
    """Sequential CDR_LE reads of one payload (alignment relative to the body after 4 bytes)."""

    def __init__(self, payload: memoryview) -> None:
        if len(payload) < 4 or payload[0] != 0 or payload[1] != 1:
            raise _Layout
        self.p = payload
        self.pos = 4

    def _align(self, n: int) -> None:
        self.pos += (-(self.pos - 4)) % n

    def u8(self) -> int:
        v = self.p[self.pos]
        self.pos += 1
        return int(v)

    def u32(self) -> int:
        self._align(4)
        v = struct.unpack_from("<I", self.p, self.pos)[0]
        self.pos += 4
        return int(v)

    def i32(self) -> int:
        self._align(4)
        v = struct.unpack_from("<i", self.p, self.pos)[0]
        self.pos += 4
        return int(v)

    def string(self) -> str:
        n = self.u32()
        if n == 0 or self.pos + n > len(self.p):
            raise _Layout
        raw = bytes(self.p[self.pos : self.pos + n - 1])
        self.pos += n
        return raw.decode("utf-8")

    def stamp(self) -> int:
        sec = self.i32()
        return sec * _NS + self.u32()


def _small_fast(cid: int, generic: GenericDecoder, parse: Any) -> list[Any] | None:
    """Parse each message of a small channel by hand; None if any message does not fit."""
    out = []
    try:
        for t, payload in iter_payloads(generic.by_channel[cid]):
            r = _CdrReader(payload)
            out.append(parse(t, r))
            if r.pos > len(payload):
                return None
    except (_Layout, struct.error, IndexError, UnicodeDecodeError):
        return None
    return out


def _ep_event(t: int, r: _CdrReader) -> tuple[int, str, str, int, str]:
    stamp = r.stamp() or t  # an unset header stamp falls back to the log time
    r.string()  # frame_id
    return stamp, r.string(), r.string(), r.u32(), r.string()


def _audio_info(_t: int, r: _CdrReader) -> tuple[int, int, str]:
    channels = r.u8()
    rate = r.u32()
    return rate, channels, r.string()


def decode_ep_events(cid: int, generic: GenericDecoder) -> list[tuple[int, str, str, int, str]] | None:
    """tactilecli_msgs/EpEvent -> (stamp ns, ep, kind, index, params_json) per message, or None."""
    return _small_fast(cid, generic, _ep_event)


def decode_audio_info(cid: int, generic: GenericDecoder) -> tuple[int, int, str] | None:
    """First audio_common_msgs/AudioInfo -> (sample_rate, channels, sample_format), or None."""
    got = _small_fast(cid, generic, _audio_info)
    return got[0] if got else None


class GenericDecoder:
    """rosbags CDR deserialisation with types parsed from the recording's own schemas."""

    def __init__(self, path: str, channels: dict[int, ChannelInfo], messages: dict[int, Messages]) -> None:
        self.path = path
        self.channels = channels
        self.by_channel = messages
        self._store: Any = None
        self._registered: set[int] = set()
        self._lock = threading.Lock()  # streams may be decoded in threads (reader prefetch)

    def _typestore(self, ch: ChannelInfo) -> Any:
        with self._lock:
            return self._typestore_locked(ch)

    def _typestore_locked(self, ch: ChannelInfo) -> Any:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        if self._store is None:
            self._store = get_typestore(Stores.EMPTY)
        if ch.id not in self._registered:
            if ch.schema_encoding != "ros2msg":
                raise RecordingError(
                    f"{self.path}: topic {ch.topic} has schema encoding {ch.schema_encoding!r}; "
                    "expected 'ros2msg' (ROS 2 .msg definitions)"
                )
            if ch.message_encoding != "cdr":
                raise RecordingError(
                    f"{self.path}: topic {ch.topic} has message encoding {ch.message_encoding!r}; expected 'cdr'"
                )
            try:
                text = ch.schema_data.decode("utf-8")
                self._store.register(get_types_from_msg(text, ch.schema_name))
            except Exception as exc:  # rosbags raises its own parse errors and others
                raise CorruptRecordingError(
                    f"{self.path}: schema {ch.schema_name!r} of topic {ch.topic} does not parse ({exc})"
                ) from exc
            self._registered.add(ch.id)
        return self._store

    def messages(self, cid: int) -> Iterator[tuple[int, Any]]:
        """(log_time, rosbags message object) per message of channel ``cid``."""
        ch = self.channels[cid]
        store = self._typestore(ch)
        for t, payload in iter_payloads(self.by_channel[cid]):
            try:
                yield t, store.deserialize_cdr(bytes(payload), ch.schema_name)
            except Exception as exc:  # rosbags SerdeError, struct.error, IndexError on damaged bytes
                raise CorruptRecordingError(
                    f"{self.path}: message on {ch.topic} at log time {t} ns does not decode as "
                    f"{ch.schema_name} ({type(exc).__name__}: {exc})"
                ) from exc
