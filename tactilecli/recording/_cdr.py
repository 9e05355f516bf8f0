"""Hand-packed ROS 2 CDR (little-endian, XCDR1) payloads for the toolkit's fixed-layout messages.

A CDR payload is a 4-byte encapsulation header (``00 01 00 00`` = CDR_LE) followed by the body;
every primitive is aligned to its own size *relative to the body start*. Strings are ``u32 length
(including the NUL) | bytes | NUL``; sequences are ``u32 count | elements``.

The hot-path packers (:func:`wrench_struct`, :func:`audio_prefix`) precompute one
``struct.Struct`` per frame id that packs the whole MCAP Message record in a single call.
Everything else goes through :class:`CdrBuilder` (rare messages) or rosbags (generic messages).
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Sequence

import numpy as np

from tactilecli.recording._mcap import MSG, RECORD_HEAD

__all__ = [
    "CDR_LE",
    "CdrBuilder",
    "MSG_RECORD_HEAD",
    "STAMPED",
    "audio_head_struct",
    "joint_state_struct",
    "vector6_struct",
]

CDR_LE = b"\x00\x01\x00\x00"


class STAMPED:
    """A payload that starts with a std_msgs/Header: byte offsets from the payload's start."""

    KIND = 1  # encapsulation byte 1: 0x01 = CDR_LE (byte 0 is 0x00)
    BODY = 4  # the CDR body after the encapsulation; alignment is relative to here
    SEC = 4  # i32 header.stamp.sec
    NANOSEC = 8  # u32 header.stamp.nanosec
    FRAME_ID_LEN = 12  # u32 length of header.frame_id, its NUL included
    FRAME_ID = 16  # frame_id's bytes; where the fields after it lie depends on its length

#: MCAP Message record header: opcode, record length, channel id, sequence, log time, publish time.
MSG_RECORD_HEAD = MSG.HEAD.format.lstrip("<")


def _pad(pos: int, align: int) -> int:
    return (-pos) % align


@functools.cache
def vector6_struct(frame_id: str) -> tuple[struct.Struct, int, bytes]:
    """Whole Message record for WrenchStamped / TwistStamped (header + 6 float64).

    Returns (struct, record_body_length, frame_id bytes with NUL). Pack with
    ``(opcode, length, channel, seq, log, pub, CDR_LE, sec, nanosec, strlen, frame, *six)``.
    """
    frame = frame_id.encode("utf-8") + b"\x00"
    body_pos = 8 + 4 + len(frame)  # stamp + string length + string, relative to body start
    pad = _pad(body_pos, 8)
    fmt = f"<{MSG_RECORD_HEAD}4siII{len(frame)}s{pad}x6d"
    st = struct.Struct(fmt)
    return st, st.size - RECORD_HEAD, frame


@functools.cache
def audio_head_struct(frame_id: str) -> tuple[struct.Struct, int, bytes]:
    """Message record head for AudioDataStamped up to and including the data length field.

    Returns (struct, size of the CDR payload before the data bytes, frame bytes). The record is
    ``head + data``; the record length is ``head.size - 9 + len(data)``.
    """
    frame = frame_id.encode("utf-8") + b"\x00"
    body_pos = 8 + 4 + len(frame)
    pad = _pad(body_pos, 4)
    fmt = f"<{MSG_RECORD_HEAD}4siII{len(frame)}s{pad}xI"
    st = struct.Struct(fmt)
    return st, st.size - MSG.PAYLOAD, frame


class CdrBuilder:
    """Append-only CDR_LE body builder (alignment relative to the body start)."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def _align(self, n: int) -> None:
        self.buf.extend(b"\x00" * _pad(len(self.buf), n))

    def u8(self, v: int) -> CdrBuilder:
        self.buf.extend(struct.pack("<B", v))
        return self

    def u32(self, v: int) -> CdrBuilder:
        self._align(4)
        self.buf.extend(struct.pack("<I", v))
        return self

    def i32(self, v: int) -> CdrBuilder:
        self._align(4)
        self.buf.extend(struct.pack("<i", v))
        return self

    def string(self, s: str) -> CdrBuilder:
        raw = s.encode("utf-8") + b"\x00"
        self.u32(len(raw))
        self.buf.extend(raw)
        return self

    def strings(self, items: Sequence[str]) -> CdrBuilder:
        self.u32(len(items))
        for s in items:
            self.string(s)
        return self

    def f64_seq(self, values: np.ndarray) -> CdrBuilder:
        self.u32(int(values.shape[0]))
        if values.shape[0]:
            self._align(8)
            self.buf.extend(np.ascontiguousarray(values, dtype="<f8").tobytes())
        return self

    def u8_seq(self, data: bytes) -> CdrBuilder:
        self.u32(len(data))
        self.buf.extend(data)
        return self

    def header(self, t_ns: int, frame_id: str) -> CdrBuilder:
        sec, nsec = divmod(t_ns, 1_000_000_000)
        self.i32(sec)
        self.u32(nsec)
        return self.string(frame_id)

    def payload(self) -> bytes:
        return CDR_LE + bytes(self.buf)


@functools.cache
def joint_state_struct(
    frame_id: str, names: tuple[str, ...], n_pos: int, n_vel: int, n_eff: int
) -> tuple[struct.Struct, bytes, bytes]:
    """Whole Message record for a JointState with these names and sequence lengths.

    Returns (struct, names_block, frame bytes). Pack with ``(head6..., CDR_LE, sec, nanosec, strlen, frame,
    names_block, n_pos, *position, n_vel, *velocity, n_eff, *effort)``.
    """
    frame = frame_id.encode("utf-8") + b"\x00"
    pos = 8 + 4 + len(frame)
    fmt = [f"<{MSG_RECORD_HEAD}4siII{len(frame)}s"]
    # The block starts 4-aligned and holds only 4-aligned items and bytes, so it packs alike anywhere.
    block = bytes(CdrBuilder().strings(names).buf)
    fmt.append(f"{_pad(pos, 4)}x{len(block)}s")
    pos += _pad(pos, 4) + len(block)
    for n in (n_pos, n_vel, n_eff):
        fmt.append(f"{_pad(pos, 4)}xI")
        pos += _pad(pos, 4) + 4
        if n:
            fmt.append(f"{_pad(pos, 8)}x{n}d")
            pos += _pad(pos, 8) + 8 * n
    return struct.Struct("".join(fmt)), block, frame
