"""One pass over an MCAP file's data section: schemas, channels, metadata and messages by channel.

The scan reads the file into memory and walks the top-level records. Each chunk is decompressed
and CRC-checked; its Message Index records (written right after it) give every message's offset,
so messages are located with numpy rather than parsed one by one. A chunk without indexes (or
messages outside chunks) is walked record by record.

Damage handling:

* a record that runs past the end of a file that has no footer (a recorder that crashed) ends
  the scan: everything before it is kept and :attr:`Scan.truncated_at` says where the cut is;
* a CRC mismatch, a chunk that does not decompress, an impossible length inside a file that is
  complete, or an unknown reserved opcode raise :class:`CorruptRecordingError` naming file and
  offset.
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.errors import CorruptRecordingError, RecordingError
from tactilecli.recording import _compiled
from tactilecli.recording._mcap import CHUNK, MAGIC, MSG, OP, RECORD_HEAD

try:  # python-isal's CRC-32 (same polynomial as zlib's) is ~10x faster on x86 with PCLMUL
    from isal.isal_zlib import crc32 as _crc32
except ImportError:  # pragma: no cover - isal is a dependency; zlib is the fallback
    _crc32 = zlib.crc32

__all__ = ["ChannelInfo", "Messages", "Scan", "scan_mcap"]

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_IDX = struct.Struct("<HI")
_MAX_UNCOMPRESSED = 1 << 32  # 4 GiB: larger chunk sizes are taken as corruption
_PARALLEL_BYTES = 8 << 20  # decompress in threads above this much chunk data


@dataclass
class ChannelInfo:
    id: int
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes


@dataclass
class Messages:
    """All messages of one channel: parts of decompressed chunk buffers.

    Each part is (buffer uint8 array, record offsets int64 [n]) where an offset points at the
    Message record's opcode inside the buffer.
    """

    parts: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    @property
    def count(self) -> int:
        return int(sum(p[1].shape[0] for p in self.parts))


@dataclass
class Scan:
    path: Path
    size: int
    profile: str
    library: str
    channels: dict[int, ChannelInfo]
    messages: dict[int, Messages]
    metadata: dict[str, dict[str, str]]
    attachments: int = 0
    chunk_count: int = 0
    complete: bool = True
    truncated_at: int | None = None  # byte offset of the first incomplete record
    last_good_offset: int = 0  # end of the last complete record
    schema_names: dict[int, str] = field(default_factory=dict)
    #: (buffer, offsets, channel ids) of every chunk message in file order, where the compiled
    #: walk located them (``_decode.decode_located`` decodes many channels in one sweep).
    located: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


class _Cursor:
    """Bounds-checked little-endian reads from a bytes object."""

    __slots__ = ("data", "pos", "end", "where")

    def __init__(self, data: bytes | bytearray | memoryview, pos: int, end: int, where: str) -> None:
        self.data, self.pos, self.end, self.where = data, pos, end, where

    def need(self, n: int) -> None:
        if n < 0 or self.pos + n > self.end:
            raise CorruptRecordingError(f"{self.where}: field runs past its record (at offset {self.pos})")

    def u16(self) -> int:
        self.need(2)
        v = _U16.unpack_from(self.data, self.pos)[0]
        self.pos += 2
        return int(v)

    def u32(self) -> int:
        self.need(4)
        v = _U32.unpack_from(self.data, self.pos)[0]
        self.pos += 4
        return int(v)

    def u64(self) -> int:
        self.need(8)
        v = _U64.unpack_from(self.data, self.pos)[0]
        self.pos += 8
        return int(v)

    def raw(self, n: int) -> bytes:
        self.need(n)
        v = bytes(self.data[self.pos : self.pos + n])
        self.pos += n
        return v

    def string(self) -> str:
        raw = self.raw(self.u32())
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise CorruptRecordingError(f"{self.where}: string is not UTF-8 (at offset {self.pos})") from exc

    def str_map(self) -> dict[str, str]:
        length = self.u32()
        self.need(length)
        stop = self.pos + length
        out: dict[str, str] = {}
        while self.pos < stop:
            k = self.string()
            out[k] = self.string()
        if self.pos != stop:
            raise CorruptRecordingError(f"{self.where}: map overruns its length (at offset {self.pos})")
        return out


class _Walker:
    def __init__(self, path: Path, data: bytes) -> None:
        self.path = path
        self.name = str(path)
        self.data = data
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.pending_channels: dict[int, tuple[int, str, str]] = {}
        self.messages: dict[int, Messages] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments = 0
        self.chunk_count = 0
        self.located: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    # -------------------------------------------------------------- definitions

    def schema(self, cur: _Cursor) -> None:
        sid = cur.u16()
        name = cur.string()
        enc = cur.string()
        data = cur.raw(cur.u32())
        if sid != 0:
            self.schemas[sid] = (name, enc, data)
            self._resolve()

    def channel(self, cur: _Cursor) -> None:
        cid = cur.u16()
        sid = cur.u16()
        topic = cur.string()
        enc = cur.string()
        cur.str_map()
        if cid not in self.channels:
            self.pending_channels[cid] = (sid, topic, enc)
            self._resolve()

    def _resolve(self) -> None:
        for cid, (sid, topic, enc) in list(self.pending_channels.items()):
            if sid == 0 or sid in self.schemas:
                name, senc, data = self.schemas.get(sid, ("", "", b""))
                self.channels[cid] = ChannelInfo(cid, topic, enc, name, senc, data)
                del self.pending_channels[cid]

    def _msgs(self, cid: int) -> Messages:
        m = self.messages.get(cid)
        if m is None:
            m = self.messages[cid] = Messages()
        return m

    # -------------------------------------------------------------- chunks

    def chunk_ref(self, cur: _Cursor, offset: int, indexes: list[tuple[int, int, int]]) -> _ChunkRef:
        """Parse a Chunk record's header; the payload stays in the file buffer."""
        where = f"{self.name}: chunk at offset {offset}"
        cur.where = where
        cur.need(CHUNK.HEAD.size)
        _start, _end, usize, crc = CHUNK.HEAD.unpack_from(cur.data, cur.pos)
        cur.pos += CHUNK.HEAD.size
        compression = cur.string()
        clen = cur.u64()
        cur.need(clen)
        if usize > _MAX_UNCOMPRESSED:
            raise CorruptRecordingError(f"{where}: uncompressed size {usize} is impossible")
        if compression == "lz4" and usize > 256 * clen + 1024:  # lz4 cannot expand more than 255:1
            raise CorruptRecordingError(f"{where}: uncompressed size {usize} is impossible for {clen} lz4 bytes")
        if compression not in ("", "zstd", "lz4"):
            raise RecordingError(f"{where}: unsupported chunk compression {compression!r} (expected zstd, lz4 or none)")
        return _ChunkRef(offset, compression, cur.pos, clen, usize, crc, indexes)

    def load_chunks(self, refs: list[_ChunkRef]) -> None:
        """Decompress every chunk into one buffer, check CRCs, then locate messages in order.

        Uncompressed chunks are used in place (in the file buffer); compressed ones are
        decompressed into one shared buffer. Messages are then located for all chunks at once.
        """
        big, placed = self._place(refs)
        for err in self._inflate_all(refs, placed, big):
            if err is not None:
                raise err
        self.chunk_count += len(refs)
        arrays = {id(self.data): np.frombuffer(self.data, dtype=np.uint8), id(big): big}
        if _compiled.enabled() and self._locate_compiled(refs, placed, arrays):
            return
        self._locate_numpy(refs, placed, arrays, big)

    def _place(self, refs: list[_ChunkRef]) -> tuple[np.ndarray, list[tuple[Any, int]]]:
        """One buffer for every compressed chunk's records, and where each chunk's records lie:
        (buffer, start) - the file buffer for uncompressed chunks, the new one for the others."""
        total = sum(r.usize for r in refs if r.compression)
        try:
            big = np.empty(total, dtype=np.uint8)  # not zero-filled: every byte is decompressed into
        except MemoryError:
            raise RecordingError(f"{self.name}: chunks claim {total} bytes uncompressed; not enough memory") from None
        base = 0
        placed: list[tuple[Any, int]] = []
        for r in refs:
            if r.compression == "":
                placed.append((self.data, r.start))
            else:
                placed.append((big, base))
                base += r.usize
        return big, placed

    def _inflate_all(self, refs: list[_ChunkRef], placed: list[tuple[Any, int]],
                     big: np.ndarray) -> list[CorruptRecordingError | None]:
        """Decompress and CRC-check every chunk (in threads for big files); one error or None each."""
        mv = big.data  # a memoryview of the array (typeshed's 3.11 Buffer has no ndarray)
        data = memoryview(self.data)
        src_addr = _address(self.data)
        big_addr = big.ctypes.data

        def inflate(k: int) -> CorruptRecordingError | None:
            r, b0 = refs[k], placed[k][1]
            payload = data[r.start : r.start + r.clen]
            if r.compression == "":
                return _check_plain(r, payload, self.name)
            return _inflate(r, payload, mv[b0 : b0 + r.usize], src_addr, big_addr + b0, self.name)

        # zstd, lz4 and crc32 release the GIL: big files decompress on all cores.
        work = sum(r.usize for r in refs)
        if work > _PARALLEL_BYTES and len(refs) > 1 and (os.cpu_count() or 1) > 1:
            from concurrent.futures import ThreadPoolExecutor

            workers = min(4, os.cpu_count() or 1, len(refs))
            # One task per thread, every workers-th chunk each: no per-chunk hand-off.
            with ThreadPoolExecutor(max_workers=workers) as pool:
                got = list(pool.map(lambda w: [inflate(k) for k in range(w, len(refs), workers)], range(workers)))
            return [got[k % workers][k // workers] for k in range(len(refs))]
        return [inflate(k) for k in range(len(refs))]

    def _locate_numpy(self, refs: list[_ChunkRef], placed: list[tuple[Any, int]], arrays: dict[int, np.ndarray],
                      big: np.ndarray) -> None:
        """Chunks whose indexes tile them exactly take the vectorised path; others are walked."""
        indexed = [k for k, r in enumerate(refs) if r.indexes]
        for k, r in enumerate(refs):
            if not r.indexes:
                src, b0 = placed[k]
                self._walk_inner(src, arrays[id(src)], b0, b0 + r.usize, f"{self.name}: chunk at offset {r.offset}")
        for key in (id(self.data), id(big)):
            ks = [k for k in indexed if id(placed[k][0]) == key]
            if ks:
                self._indexed_all(placed[ks[0]][0], arrays[key], [refs[k] for k in ks], [placed[k][1] for k in ks])
        # One part per channel per buffer: offsets are buffer-global.
        for m in self.messages.values():
            merged: dict[int, tuple[np.ndarray, list[np.ndarray]]] = {}
            for b, o in m.parts:
                merged.setdefault(id(b), (b, []))[1].append(o)
            # Chunks lie in each buffer in file order, so sorting the offsets restores file order
            # even where unindexed chunks (a cut file's last ones) were walked before the rest.
            m.parts = [(b, np.sort(np.concatenate(os_)) if len(os_) > 1 else os_[0]) for b, os_ in merged.values()]

    def _locate_compiled(self, refs: list[_ChunkRef], placed: list[tuple[Any, int]], arrays: dict[int, np.ndarray]) -> bool:
        """Locate every chunk's messages with the compiled walk (``_compiled``); False leaves it
        to the numpy path below (records other than messages in a chunk, messages outside
        chunks, chunks in two buffers, any damage), which then gives the same result or the error.
        """
        if not refs or self.messages or len({id(p[0]) for p in placed}) != 1:
            return False
        k = _compiled.kernels()
        buf = arrays[id(placed[0][0])]
        bases = np.fromiter((b0 for _b, b0 in placed), dtype=np.int64, count=len(refs))
        ends = bases + np.fromiter((r.usize for r in refs), dtype=np.int64, count=len(refs))
        known = np.zeros(1 << 16, dtype=np.uint8)
        known[list(self.channels)] = 1
        cap = int(((ends - bases) // MSG.PAYLOAD + 1).sum())  # a Message record takes at least MSG.PAYLOAD bytes
        offs = np.empty(cap, dtype=np.int64)  # untouched pages cost nothing
        cids = np.empty(cap, dtype=np.uint16)
        first = np.empty(len(refs) + 1, dtype=np.int64)
        n = int(k.locate(buf, bases, ends, known, offs, cids, first))
        if n < 0:
            return False
        offs, cids = offs[:n], cids[:n]
        index = [(j, cid, pos, cnt) for j, r in enumerate(refs) for cid, pos, cnt in r.indexes if cnt]
        if index:
            table = np.array(index, dtype=np.int64)
            data = arrays[id(self.data)]
            if not k.check_index(data, table, bases, first, offs, cids, np.zeros(n, dtype=np.uint8)):
                return False
        # One part per channel, offsets in file order (the numpy path's order after its sort).
        present = np.flatnonzero(np.bincount(cids, minlength=1)) if n else np.zeros(0, dtype=np.int64)
        for cid in present.tolist():
            self._msgs(cid).parts.append((buf, offs[cids == cid]))
        self.located = (buf, offs, cids)
        return True

    def _indexed_all(self, records: Any, buf: np.ndarray, refs: list[_ChunkRef], bases: list[int]) -> None:
        """Locate the messages of many chunks (all in ``buf``) through their Message Index records.

        Checked with numpy: every indexed record is a Message of the indexed channel, inside its
        chunk, and records do not overlap. A chunk whose indexed records do not cover it exactly
        (schemas or channels inside, unindexed messages) has its gaps walked record by record.
        """
        entries = self._index_entries(refs)
        if entries is None:
            for r, b0 in zip(refs, bases, strict=True):
                self._walk_inner(records, buf, b0, b0 + r.usize, f"{self.name}: chunk at offset {r.offset}")
            return
        cids, cid_all, chunk_all, local_u = entries
        usize = np.array([r.usize for r in refs], dtype=np.int64)
        base = np.array(bases, dtype=np.int64)
        offs, ends = self._check_targets(buf, refs, usize, base, cid_all, chunk_all, local_u)
        order = np.argsort(offs, kind="stable")
        so, se = offs[order], ends[order]
        if (so[1:] < se[:-1]).any():
            k = int(chunk_all[order][1:][np.argmax(so[1:] < se[:-1])])
            raise CorruptRecordingError(f"{self.name}: chunk at offset {refs[k].offset}: message index entries overlap")
        covered = np.zeros(len(refs), dtype=np.int64)  # bytes of each chunk its indexed records span
        firsts = np.flatnonzero(np.r_[True, chunk_all[1:] != chunk_all[:-1]])
        covered[chunk_all[firsts]] = np.add.reduceat(ends - offs, firsts)  # chunk_all runs chunk by chunk
        for k in np.nonzero(covered != usize)[0].tolist():
            self._walk_gaps(records, buf, refs[k], bases[k], so[chunk_all[order] == k], se[chunk_all[order] == k])
        unknown = set(cids) - set(self.channels)
        if unknown:
            raise CorruptRecordingError(f"{self.name}: message index for unknown channel {min(unknown)}")
        # Each channel's messages in file (= write) order, so jumps back in time stay visible.
        cs = cid_all[order]
        for cid in sorted(set(cids)):
            self._msgs(cid).parts.append((buf, so[cs == cid]))

    def _index_entries(self, refs: list[_ChunkRef]) -> tuple[list[int], np.ndarray, np.ndarray, np.ndarray] | None:
        """Every index entry of these chunks: (the indexed channels, then per entry its channel,
        its chunk's position in ``refs`` and its record's offset in the chunk, uint64); None
        where the chunks' indexes list no message."""
        offs_l, cids, chunks, counts = [], [], [], []
        for k, r in enumerate(refs):
            for cid, pos, n in r.indexes:
                if n:
                    e = np.frombuffer(self.data, dtype="<u8", count=2 * n, offset=pos).reshape(n, 2)
                    offs_l.append(e[:, 1])  # (log time, offset) pairs
                    cids.append(cid)
                    chunks.append(k)
                    counts.append(n)
        if not offs_l:
            return None
        counts_a = np.asarray(counts, dtype=np.int64)
        cid_all = np.repeat(np.asarray(cids, dtype=np.int64), counts_a)
        chunk_all = np.repeat(np.asarray(chunks, dtype=np.int64), counts_a)
        return cids, cid_all, chunk_all, np.concatenate(offs_l)

    def _check_targets(self, buf: np.ndarray, refs: list[_ChunkRef], usize: np.ndarray, base: np.ndarray,
                       cid_all: np.ndarray, chunk_all: np.ndarray, local_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(start, end) in ``buf`` of each indexed record, checked to be a Message of the indexed
        channel that lies inside its chunk."""
        bad = local_u > (usize[chunk_all] - MSG.PAYLOAD).clip(0).astype(np.uint64)
        if bad.any():
            k = int(chunk_all[np.argmax(bad)])
            raise CorruptRecordingError(
                f"{self.name}: chunk at offset {refs[k].offset}: a message index points outside the chunk"
            )
        offs = local_u.astype(np.int64) + base[chunk_all]
        head = MSG.CHANNEL + 2  # opcode, length, channel
        win = np.lib.stride_tricks.as_strided(
            buf, shape=(max(buf.shape[0] - head + 1, 0), head), strides=(1, 1), writeable=False
        )
        heads = win[offs]  # the first `head` bytes of every indexed record, without an index array
        lens = np.ascontiguousarray(heads[:, MSG.LENGTH : MSG.LENGTH + 8]).view("<u8").reshape(-1)
        rec_cid = heads[:, MSG.CHANNEL].astype(np.int64) | (heads[:, MSG.CHANNEL + 1].astype(np.int64) << 8)
        ok = (
            (heads[:, MSG.OPCODE] == OP.MESSAGE)
            & (rec_cid == cid_all)
            & (lens >= MSG.MIN_LENGTH)
            & (lens <= usize[chunk_all].astype(np.uint64))
        )
        ends = offs + RECORD_HEAD + lens.astype(np.int64)
        ok &= ends <= base[chunk_all] + usize[chunk_all]
        if not ok.all():
            k = int(chunk_all[np.argmin(ok)])
            raise CorruptRecordingError(
                f"{self.name}: chunk at offset {refs[k].offset}: message index does not match the chunk's records"
            )
        return offs, ends

    def _walk_gaps(self, records: Any, buf: np.ndarray, r: _ChunkRef, b0: int, ko: np.ndarray, ke: np.ndarray) -> None:
        """Walk, record by record, what the chunk's indexed records (sorted: starts ``ko``, ends
        ``ke``) leave uncovered of it (the chunk's records start at ``b0``)."""
        gap_starts = np.concatenate([[b0], ke])
        gap_ends = np.concatenate([ko, [b0 + r.usize]])
        for g in np.nonzero(gap_ends > gap_starts)[0].tolist():
            self._walk_inner(
                records, buf, int(gap_starts[g]), int(gap_ends[g]), f"{self.name}: chunk at offset {r.offset}"
            )

    def _walk_inner(self, records: bytearray, buf: np.ndarray, pos: int, end: int, where: str) -> None:
        per_channel: dict[int, list[int]] = {}
        while pos < end:
            if pos + RECORD_HEAD > end:
                raise CorruptRecordingError(f"{where}: record header runs past the chunk end (at {pos})")
            op, length = _REC.unpack_from(records, pos)
            body = pos + RECORD_HEAD
            if length > end - body:
                raise CorruptRecordingError(f"{where}: record at {pos} runs past the chunk end (length {length})")
            cur = _Cursor(records, body, body + length, where)
            if op == OP.MESSAGE:
                cur.need(MSG.MIN_LENGTH)
                cid = _U16.unpack_from(records, body)[0]
                if cid not in self.channels:
                    raise CorruptRecordingError(f"{where}: message at {pos} on unknown channel {cid}")
                per_channel.setdefault(cid, []).append(pos)
            elif op == OP.SCHEMA:
                self.schema(cur)
            elif op == OP.CHANNEL:
                self.channel(cur)
            elif op == 0 or 0x10 <= op < 0x80:
                raise CorruptRecordingError(f"{where}: unknown record opcode 0x{op:02x} at {pos}")
            pos = body + length
        for cid, offs in per_channel.items():
            self._msgs(cid).parts.append((buf, np.asarray(offs, dtype=np.int64)))


@dataclass
class _ChunkRef:
    offset: int
    compression: str
    start: int
    clen: int
    usize: int
    crc: int
    indexes: list[tuple[int, int, int]]


def _check_plain(r: _ChunkRef, payload: memoryview, name: str) -> CorruptRecordingError | None:
    """An uncompressed chunk: its length against the header, its CRC."""
    if r.clen != r.usize:
        return CorruptRecordingError(
            f"{name}: chunk at offset {r.offset}: uncompressed chunk holds {r.clen} bytes, header says {r.usize}"
        )
    return _check_crc(r, payload, name)


def _inflate(r: _ChunkRef, payload: memoryview, out: memoryview, src_addr: int, dst_addr: int,
             name: str) -> CorruptRecordingError | None:
    """Decompress ``payload`` into exactly ``out`` (at ``dst_addr``; the payload at ``src_addr +
    r.start``): the C library through ctypes, else the Python binding, which then names the
    damage; then check the CRC."""
    if not (src_addr and r.usize and _NATIVE.into(r.compression, src_addr + r.start, r.clen, dst_addr, r.usize)):
        where = f"{name}: chunk at offset {r.offset}"
        try:
            got = _decompress_py(r, payload, out)
        except Exception as exc:  # zstd.ZstdError, lz4 RuntimeError: both mean damaged bytes
            err = CorruptRecordingError(f"{where}: {r.compression} data does not decompress ({exc})")
            err.__cause__ = exc
            return err
        if got != r.usize:
            return CorruptRecordingError(
                f"{where}: decompressed to {'more than ' if got > r.usize else ''}{got} bytes, header says {r.usize}"
            )
    return _check_crc(r, out, name)


def _decompress_py(r: _ChunkRef, payload: memoryview, out: memoryview) -> int:
    """Decompress with the zstandard / lz4 bindings into ``out``; the bytes produced (one more
    than ``r.usize`` where the data holds more)."""
    if r.compression == "zstd":
        import zstandard

        with zstandard.ZstdDecompressor().stream_reader(payload, read_across_frames=True) as reader:
            got = reader.readinto(out) if r.usize else 0
            if got == r.usize and reader.read(1):
                got += 1
        return int(got)
    import lz4.frame

    dec = lz4.frame.LZ4FrameDecompressor()
    raw = dec.decompress(bytes(payload), max_length=r.usize)
    got = len(raw) + (0 if dec.eof else 1)
    if got == r.usize:
        out[:] = raw
    return got


def _check_crc(r: _ChunkRef, out: memoryview, name: str) -> CorruptRecordingError | None:
    if r.crc != 0:
        computed = _crc32(out)
        if computed != r.crc:
            return CorruptRecordingError(
                f"{name}: chunk at offset {r.offset}: CRC mismatch (stored 0x{r.crc:08x}, computed 0x{computed:08x})"
            )
    return None


class _Native:
    """zstd / lz4 frame decompression straight into a caller's buffer, through ctypes.

    The C functions come from the shared objects that the ``zstandard`` and ``lz4`` wheels
    carry (they export the libraries' symbols), or else from the system's libzstd / liblz4.
    ctypes releases the GIL during each call. Every call either fills its destination exactly
    or returns False; the caller then decompresses with the Python libraries, whose outcome
    (and error message) decides.
    """

    def __init__(self) -> None:
        import threading

        self._local = threading.local()
        self._zstd: Any = None
        self._lz4: Any = None
        self._tried = False

    def _load(self) -> None:
        import ctypes
        import ctypes.util
        import glob

        self._tried = True

        def candidates(module: str, pattern: str, system: str) -> list[str]:
            # The system library first: other native code in the process (Mesa's EGL, which
            # MuJoCo's renderer loads, links libzstd) binds the same symbol names globally, and
            # calling into a wheel's private copy after that mixes two library versions' internals
            # (a segfault, seen with zstandard's _cffi module once EGL was loaded).
            found = ctypes.util.find_library(system)
            out: list[str] = [found] if found else []
            try:
                mod = __import__(module, fromlist=["_"])
                out += sorted(glob.glob(os.path.join(os.path.dirname(mod.__file__ or ""), pattern)))
            except ImportError:
                pass
            return out

        vp, sz = ctypes.c_void_p, ctypes.c_size_t
        for lib_path in candidates("zstandard", "_cffi*", "zstd"):
            try:
                lib = ctypes.CDLL(lib_path)
                lib.ZSTD_createDCtx.restype = vp
                lib.ZSTD_createDCtx.argtypes = []
                lib.ZSTD_decompressDCtx.restype = sz
                lib.ZSTD_decompressDCtx.argtypes = [vp, vp, sz, vp, sz]
                self._zstd = lib
                break
            except (OSError, AttributeError):
                continue
        for lib_path in candidates("lz4.frame", "_frame*", "lz4"):
            try:
                lib = ctypes.CDLL(lib_path)
                lib.LZ4F_createDecompressionContext.restype = sz
                lib.LZ4F_createDecompressionContext.argtypes = [ctypes.POINTER(vp), ctypes.c_uint]
                lib.LZ4F_resetDecompressionContext.restype = None
                lib.LZ4F_resetDecompressionContext.argtypes = [vp]
                lib.LZ4F_decompress.restype = sz
                lib.LZ4F_decompress.argtypes = [vp, vp, ctypes.POINTER(sz), vp, ctypes.POINTER(sz), vp]
                lib.LZ4F_isError.restype = ctypes.c_uint
                lib.LZ4F_isError.argtypes = [sz]
                self._lz4 = lib
                break
            except (OSError, AttributeError):
                continue

    def into(self, compression: str, src: int, clen: int, dst: int, usize: int) -> bool:
        """Decompress ``clen`` bytes at address ``src`` into exactly ``usize`` bytes at ``dst``."""
        if not self._tried:
            self._load()
        loc = self._local
        if compression == "zstd":
            lib = self._zstd
            if lib is None:
                return False
            ctx = getattr(loc, "zstd", None)
            if ctx is None:
                ctx = loc.zstd = lib.ZSTD_createDCtx()
                if not ctx:
                    return False
            return int(lib.ZSTD_decompressDCtx(ctx, dst, usize, src, clen)) == usize
        lib = self._lz4
        if lib is None:
            return False
        import ctypes

        ctx = getattr(loc, "lz4", None)
        if ctx is None:
            ctx = ctypes.c_void_p()
            if lib.LZ4F_isError(lib.LZ4F_createDecompressionContext(ctypes.byref(ctx), 100)):
                return False
            loc.lz4 = ctx
        else:
            lib.LZ4F_resetDecompressionContext(ctx)
        out_n, in_n = ctypes.c_size_t(usize), ctypes.c_size_t(clen)
        hint = int(lib.LZ4F_decompress(ctx, dst, ctypes.byref(out_n), src, ctypes.byref(in_n), None))
        # 0: the frame ended; every input byte used and every output byte written.
        return hint == 0 and out_n.value == usize and in_n.value == clen


_NATIVE = _Native()


def _address(data: Any) -> int:
    """Address of the first byte of a bytes object or memory map (0 when empty)."""
    return int(np.frombuffer(data, dtype=np.uint8).ctypes.data) if len(data) else 0


def _map_file(path: Path) -> Any:
    """The file's bytes: a read-only memory map (bytes for empty or tiny files)."""
    try:
        with path.open("rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size < 1 << 16:
                return f.read()
            return mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read ({exc.strerror or exc})") from exc


def _check_magic(name: str, data: Any) -> None:
    if not len(data):
        raise RecordingError(f"{name}: empty file (expected an MCAP recording)")
    if data[: len(MAGIC)] != MAGIC:
        if data[: len(MAGIC)] == MAGIC[: len(data[: len(MAGIC)])]:
            raise RecordingError(f"{name}: file cut at byte {len(data)} inside the MCAP magic; no messages")
        head = data[:12]
        hint = ""
        if head.startswith(b"#ROSBAG"):
            hint = " (a ROS 1 bag: name it .bag)"
        elif data[:16].startswith(b"SQLite format"):
            hint = " (a rosbag2 sqlite3 file: pass the bag's folder, the one with metadata.yaml)"
        raise RecordingError(f"{name}: not an MCAP file (starts with {head!r}, expected {MAGIC!r}){hint}")


class _TopLevel:
    """The walk over the data section's top-level records.

    Definitions and metadata go to the :class:`_Walker`; each Chunk is held (:attr:`chunk`) until
    the Message Index records after it are read, then becomes a :class:`_ChunkRef` in
    :attr:`refs`. :meth:`run` stops at Data End, at a record cut by the end of a file without
    a footer (:attr:`truncated_at`), or at the end of the bytes.
    """

    def __init__(self, w: _Walker, complete: bool) -> None:
        self.w, self.data, self.name, self.complete = w, w.data, w.name, complete
        self.profile = self.library = ""
        self.refs: list[_ChunkRef] = []
        self.chunk: tuple[int, int, int] | None = None  # (offset, body start, body end)
        self.chunk_indexes: list[tuple[int, int, int]] = []
        self.pos = len(MAGIC)
        self.last_good = self.pos  # end of the last complete record
        self.truncated_at: int | None = None

    def run(self) -> None:
        data, end = self.data, len(self.data)
        while self.pos < end:
            pos = self.pos
            if end - pos < RECORD_HEAD:
                self.truncated_at = pos
                break
            op, length = _REC.unpack_from(data, pos)
            body = pos + RECORD_HEAD
            if length > end - body:
                if self.complete:
                    raise CorruptRecordingError(
                        f"{self.name}: record at offset {pos} (opcode 0x{op:02x}) has length {length}, "
                        f"past the end of the file ({end} bytes)"
                    )
                self.truncated_at = pos
                break
            if op == OP.MESSAGE_INDEX and length >= 6:
                self.message_index(pos, body, length)
            elif not self.record(op, pos, body, length):
                self.last_good = body + length
                break
            self.pos = self.last_good = body + length
        self.flush_chunk()

    def flush_chunk(self) -> None:
        if self.chunk is not None:
            off, b0, b1 = self.chunk
            cur = _Cursor(self.data, b0, b1, f"{self.name}: chunk at offset {off}")
            self.refs.append(self.w.chunk_ref(cur, off, self.chunk_indexes))
        self.chunk, self.chunk_indexes = None, []

    def message_index(self, pos: int, body: int, length: int) -> None:
        """The common record, parsed without a _Cursor."""
        cid, nbytes = _IDX.unpack_from(self.data, body)
        if nbytes > length - 6:
            raise CorruptRecordingError(
                f"{self.name}: record at offset {pos}: field runs past its record (at offset {body + 6})"
            )
        if nbytes % 16:
            raise CorruptRecordingError(
                f"{self.name}: record at offset {pos}: message index length {nbytes} is not a multiple of 16"
            )
        if self.chunk is not None:
            self.chunk_indexes.append((cid, body + 6, nbytes // 16))

    def record(self, op: int, pos: int, body: int, length: int) -> bool:
        """Any other record; False at Data End (the walk stops)."""
        where = f"{self.name}: record at offset {pos}"
        cur = _Cursor(self.data, body, body + length, where)
        w = self.w
        if op == OP.MESSAGE_INDEX:
            cid = cur.u16()
            nbytes = cur.u32()
            cur.need(nbytes)
            if nbytes % 16:
                raise CorruptRecordingError(f"{where}: message index length {nbytes} is not a multiple of 16")
            if self.chunk is not None:
                self.chunk_indexes.append((cid, cur.pos, nbytes // 16))
            return True
        self.flush_chunk()
        if op == OP.CHUNK:
            self.chunk = (pos, body, body + length)
        elif op == OP.HEADER:
            self.profile = cur.string()
            self.library = cur.string()
        elif op == OP.SCHEMA:
            w.schema(cur)
        elif op == OP.CHANNEL:
            w.channel(cur)
        elif op == OP.MESSAGE:
            cur.need(MSG.MIN_LENGTH)
            cid = _U16.unpack_from(self.data, body)[0]
            if cid not in w.channels:
                raise CorruptRecordingError(f"{where}: message on unknown channel {cid}")
            rec = np.frombuffer(self.data, dtype=np.uint8, count=RECORD_HEAD + length, offset=pos)
            w._msgs(cid).parts.append((rec, np.zeros(1, dtype=np.int64)))
        elif op == OP.METADATA:
            mname = cur.string()
            w.metadata[mname] = cur.str_map()
        elif op == OP.ATTACHMENT:
            w.attachments += 1
        elif op == OP.DATA_END:
            return False
        elif op == 0 or 0x10 <= op < 0x80:
            raise CorruptRecordingError(f"{where}: unknown record opcode 0x{op:02x}")
        return True


def scan_mcap(path: Path) -> Scan:
    """Read ``path`` (an MCAP file) into a :class:`Scan`. See the module docstring for errors."""
    data = _map_file(path)
    name = str(path)
    _check_magic(name, data)
    complete = len(data) >= 2 * len(MAGIC) + RECORD_HEAD and data[-len(MAGIC) :] == MAGIC
    w = _Walker(path, data)
    top = _TopLevel(w, complete)
    top.run()
    w.load_chunks(top.refs)
    for cid in w.pending_channels:
        raise CorruptRecordingError(f"{name}: channel {cid} refers to a schema that is not in the file")
    truncated_at = top.truncated_at
    if truncated_at is None and top.pos >= len(data) and not complete:
        truncated_at = len(data)
    return Scan(
        path=path,
        size=len(data),
        profile=top.profile,
        library=top.library,
        channels=w.channels,
        messages=w.messages,
        metadata=w.metadata,
        attachments=w.attachments,
        chunk_count=w.chunk_count,
        complete=truncated_at is None,
        truncated_at=truncated_at,
        last_good_offset=top.last_good,
        schema_names={sid: s[0] for sid, s in w.schemas.items()},
        located=w.located,
    )
