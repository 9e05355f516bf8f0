"""numba kernels of the MCAP reader (see ``_compiled``); importing this module needs numba."""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

jit = njit(nogil=True, cache=True, boundscheck=False)


@jit
def u16(b: Any, p: int) -> np.int64:
    return np.int64(b[p]) | (np.int64(b[p + 1]) << 8)


@jit
def u32(b: Any, p: int) -> np.int64:
    return np.int64(b[p]) | (np.int64(b[p + 1]) << 8) | (np.int64(b[p + 2]) << 16) | (np.int64(b[p + 3]) << 24)


@jit
def u64(b: Any, p: int) -> np.int64:
    """A record length; anything at or above 2**62 comes back as 2**62 (larger than any file)."""
    if b[p + 7] >= 0x40:
        return np.int64(1) << 62
    v = np.int64(0)
    for k in range(7, -1, -1):
        v = (v << 8) | np.int64(b[p + k])
    return v


@jit
def i32(b: Any, p: int) -> np.int64:
    v = u32(b, p)
    return v - (np.int64(1) << 32) if v >= (np.int64(1) << 31) else v


@jit
def locate(buf: Any, starts: Any, ends: Any, known: Any, offs: Any, cids: Any, first: Any) -> int:
    """Walk the records of chunks ``[starts[k], ends[k])`` of ``buf``.

    Every record must be a Message (at least 22 bytes of body, a channel with ``known[cid]``)
    lying inside its chunk. Writes message offsets and channel ids in file order and
    ``first[k]`` = index of chunk k's first message (``first[n_chunks]`` = the total).
    ``offs`` / ``cids`` hold at least ``sum((ends - starts) // 31 + 1)`` entries. Returns the
    number of messages, or -1 where the numpy path must decide (another record type, damage).

    Each record's position depends on the previous one's length, so one walk waits a full
    memory latency per record; eight chunks are walked in turn, so that eight such waits overlap.
    """
    nch = starts.shape[0]
    region = np.empty(nch + 1, dtype=np.int64)  # chunk k writes from region[k] (at most 1 entry per 31 bytes)
    region[0] = 0
    for k in range(nch):
        region[k + 1] = region[k] + (ends[k] - starts[k]) // 31 + 1
    lanes = 8
    lane_k = np.full(lanes, -1, dtype=np.int64)
    lane_pos = np.zeros(lanes, dtype=np.int64)
    lane_w = np.zeros(lanes, dtype=np.int64)
    count = np.zeros(nch, dtype=np.int64)
    nxt = 0
    active = 0
    for ln in range(lanes):
        if nxt < nch:
            lane_k[ln] = nxt
            lane_pos[ln] = starts[nxt]
            lane_w[ln] = region[nxt]
            nxt += 1
            active += 1
    while active > 0:
        for ln in range(lanes):
            k = lane_k[ln]
            if k < 0:
                continue
            pos = lane_pos[ln]
            end = ends[k]
            if pos >= end:
                count[k] = lane_w[ln] - region[k]
                if nxt < nch:
                    lane_k[ln] = nxt
                    lane_pos[ln] = starts[nxt]
                    lane_w[ln] = region[nxt]
                    nxt += 1
                else:
                    lane_k[ln] = -1
                    active -= 1
                continue
            if pos + 9 > end:
                return -1
            length = u64(buf, pos + 1)
            body = pos + 9
            if buf[pos] != 5 or length > end - body or length < 22:
                return -1
            cid = u16(buf, body)
            if known[cid] == 0:
                return -1
            w = lane_w[ln]
            offs[w] = pos
            cids[w] = cid
            lane_w[ln] = w + 1
            lane_pos[ln] = body + length
    n = 0
    for k in range(nch):  # compact the regions (each moves to at or before where it lies)
        first[k] = n
        r = region[k]
        for j in range(count[k]):
            offs[n + j] = offs[r + j]
            cids[n + j] = cids[r + j]
        n += count[k]
    first[nch] = n
    return n


@jit
def check_index(data: Any, index: Any, bases: Any, first: Any, offs: Any, cids: Any, claimed: Any) -> bool:
    """Every Message Index entry names a walked message of its channel, each at most once.

    ``index`` int64 (m, 4): chunk, channel, byte position of the entries in ``data``, entry
    count; ``bases[k]``: where chunk k's records start in the walked buffer. Entries usually
    list a channel's messages in file order: they are matched by one forward scan, and by a
    binary search where they are not in that order.
    """
    for j in range(index.shape[0]):
        k = index[j, 0]
        cid = index[j, 1]
        pos = index[j, 2]
        lo0 = first[k]
        hi0 = first[k + 1]
        at = lo0
        for e in range(index[j, 3]):
            target = bases[k] + u64(data, pos + 16 * e + 8)
            while at < hi0 and (offs[at] < target or cids[at] != cid):
                if offs[at] >= target:
                    at = hi0  # passed it: not in file order
                    break
                at += 1
            if at < hi0 and offs[at] == target:
                i = at
                at += 1
            else:
                lo = lo0
                hi = hi0
                while lo < hi:
                    mid = (lo + hi) >> 1
                    if offs[mid] < target:
                        lo = mid + 1
                    else:
                        hi = mid
                if lo >= hi0 or offs[lo] != target:
                    return False
                i = lo
                at = lo + 1
            if cids[i] != cid or claimed[i]:
                return False
            claimed[i] = 1
    return True


@jit
def fixed_head(buf: Any, offs: Any) -> tuple[np.int64 | int, np.int64 | int]:
    """(record length incl. the 9-byte head, frame_id length) of the first record, (-1, -1) if
    it is not a CDR_LE header record inside ``buf``. The other records are checked by the
    decoders below against these (the numpy ``_Gather.fixed`` test)."""
    if offs.shape[0] == 0:
        return -1, -1
    o0 = offs[0]
    if o0 < 0 or o0 + 31 + 16 > buf.shape[0]:
        return -1, -1
    length = u64(buf, o0 + 1)
    if length < 38 or buf[o0 + 31] != 0 or buf[o0 + 32] != 1:
        return -1, -1
    return length + 9, u32(buf, o0 + 43)


@jit
def _same_head(buf: Any, o: int, rec_len: int, strlen: int) -> bool:
    return (
        o >= 0 and o + rec_len <= buf.shape[0] and u64(buf, o + 1) == rec_len - 9
        and buf[o + 31] == 0 and buf[o + 32] == 1 and u32(buf, o + 43) == strlen
    )


@jit
def _stamp(buf: Any, o: int) -> np.int64:
    return i32(buf, o + 35) * np.int64(1_000_000_000) + u32(buf, o + 39)


@jit
def vector6(buf: Any, offs: Any, rec_len: int, strlen: int, start: int, stamps: Any, vals: Any) -> bool:
    """WrenchStamped / TwistStamped records of one layout -> stamps int64 [n], vals float64 (n, 6).
    One loop: each record is checked, then its stamp and six values are copied. False: a record
    differs (the numpy path decides)."""
    for i in range(offs.shape[0]):
        o = offs[i]
        if not _same_head(buf, o, rec_len, strlen):
            return False
        stamps[i] = _stamp(buf, o)
        vals[i, :] = buf[o + start : o + start + 48].view(np.float64)
    return True


@jit
def joints(buf: Any, offs: Any, rec_len: int, strlen: int, template: Any, lo: int, counts_at: Any,
           expect: Any, data_at: Any, stamps: Any, out: Any) -> bool:
    """JointState records of one layout -> stamps int64 [n] and out float64 (3, n, n_joints).

    Each record must have the first record's head, bytes ``lo .. lo+len(template)`` (frame id
    and names) equal to ``template``, the u32 sequence length at ``counts_at[c]`` equal to
    ``expect[c]``; sequence c's values are copied from ``data_at[c]`` (skipped where -1).
    """
    t = template.shape[0]
    t8 = t // 8 * 8
    tw = template[:t8].view(np.uint64)
    m = out.shape[2]
    for i in range(offs.shape[0]):
        o = offs[i]
        if not _same_head(buf, o, rec_len, strlen):
            return False
        words = buf[o + lo : o + lo + t8].view(np.uint64)
        for j in range(tw.shape[0]):
            if words[j] != tw[j]:
                return False
        for j in range(t8, t):
            if buf[o + lo + j] != template[j]:
                return False
        for c in range(counts_at.shape[0]):
            if u32(buf, o + counts_at[c]) != expect[c]:
                return False
        stamps[i] = _stamp(buf, o)
        for c in range(3):
            a = data_at[c]
            if a >= 0:
                out[c, i, :] = buf[o + a : o + a + 8 * m].view(np.float64)
    return True


@jit
def audio(buf: Any, offs: Any, strlen: int, len_at: int, lengths: Any, stamps: Any) -> np.int64 | int:
    """Check every AudioDataStamped record against the first's layout; write data lengths and
    stamps. Returns the total data bytes, or -1 where the numpy path must decide."""
    size = buf.shape[0]
    total = np.int64(0)
    for i in range(offs.shape[0]):
        o = offs[i]
        if o < 0 or o + len_at + 4 > size:
            return -1
        if u32(buf, o + 43) != strlen or buf[o + 32] != 1:
            return -1
        rec_len = u64(buf, o + 1)
        dlen = u32(buf, o + len_at)
        if len_at + 4 + dlen > rec_len + 9 or o + len_at + 4 + dlen > size:
            return -1
        lengths[i] = dlen
        stamps[i] = _stamp(buf, o)
        total += dlen
    return total


# Slot parameters of decode_all (one row per decoded channel).
KIND, REC_LEN, STRLEN, START, T_OFF, T_LEN, OUT_I, OUT_F, N_MSG, WIDTH = range(10)
COUNTS_AT, EXPECT, DATA_AT = 10, 13, 16  # three entries each (JointState sequences)
N_PARAMS = 19
VEC6, JOINTS, AUDIO = 1, 2, 3


@jit
def decode_all(buf: Any, offs: Any, cids: Any, m0: int, m1: int, slot_of: Any, params: Any, templates: Any,
               cursor: Any, failed: Any, stamps: Any, f8: Any, lengths: Any, starts: Any) -> None:
    """Messages ``m0 .. m1`` (file order) of every decoded channel, in one sweep of ``buf``.

    ``slot_of[cid]``: the channel's slot (-1: not decoded here); ``params[slot]``: its layout
    (the constants above); ``cursor[slot]``: the slot's index of its next message (in/out).
    A slot writes stamps at ``stamps[OUT_I + j]``; vector values at ``f8[OUT_F + 6 j ..]``,
    joint sequences at ``f8[OUT_F + (c N + j) W ..]`` (N messages, W joints); audio data
    lengths and starts at ``lengths / starts[OUT_I + j]``. A record that does not fit its
    slot's layout sets ``failed[slot]``: that channel goes to the per-channel decoders.
    """
    size = buf.shape[0]
    for i in range(m0, m1):
        s = slot_of[cids[i]]
        if s < 0 or failed[s]:
            continue
        o = offs[i]
        p = params[s]
        j = cursor[s]
        cursor[s] = j + 1
        kind = p[KIND]
        if kind == AUDIO:
            len_at = p[START]
            if o + len_at + 4 > size or u32(buf, o + 43) != p[STRLEN] or buf[o + 32] != 1:
                failed[s] = 1
                continue
            dlen = u32(buf, o + len_at)
            if len_at + 4 + dlen > u64(buf, o + 1) + 9 or o + len_at + 4 + dlen > size:
                failed[s] = 1
                continue
            lengths[p[OUT_I] + j] = dlen
            starts[p[OUT_I] + j] = o + len_at + 4
            stamps[p[OUT_I] + j] = _stamp(buf, o)
            continue
        if not _same_head(buf, o, p[REC_LEN], p[STRLEN]):
            failed[s] = 1
            continue
        if kind == VEC6:
            a = p[START]
            f = p[OUT_F] + 6 * j
            f8[f : f + 6] = buf[o + a : o + a + 48].view(np.float64)
            stamps[p[OUT_I] + j] = _stamp(buf, o)
            continue
        # JOINTS
        lo = p[START]
        t0 = p[T_OFF]
        t = p[T_LEN]
        same = True
        t8 = t // 8 * 8
        if t8:
            words = buf[o + lo : o + lo + t8].view(np.uint64)
            tw = templates[t0 : t0 + t8].view(np.uint64)
            for b in range(t8 // 8):
                if words[b] != tw[b]:
                    same = False
                    break
        for b in range(t8, t):
            if buf[o + lo + b] != templates[t0 + b]:
                same = False
                break
        if same:
            for c in range(3):
                if u32(buf, o + p[COUNTS_AT + c]) != p[EXPECT + c]:
                    same = False
        if not same:
            failed[s] = 1
            continue
        w = p[WIDTH]
        n = p[N_MSG]
        for c in range(3):
            a = p[DATA_AT + c]
            if a >= 0:
                f = p[OUT_F] + (c * n + j) * w
                f8[f : f + w] = buf[o + a : o + a + 8 * w].view(np.float64)
        stamps[p[OUT_I] + j] = _stamp(buf, o)


@jit
def gather(buf: Any, starts: Any, lengths: Any, pos: Any, out: Any, i0: int, i1: int) -> None:
    """Copy the byte runs ``buf[starts[i] : starts[i] + lengths[i]]`` to ``out[pos[i]:]`` for
    i in ``i0 .. i1``, eight bytes at a time."""
    for i in range(i0, i1):
        s = starts[i]
        n = lengths[i]
        w = pos[i]
        n8 = n // 8 * 8
        if n8:
            src = buf[s : s + n8].view(np.uint64)
            dst = out[w : w + n8].view(np.uint64)
            for j in range(n8 // 8):
                dst[j] = src[j]
        for j in range(n8, n):
            out[w + j] = buf[s + j]
