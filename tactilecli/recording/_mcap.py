"""MCAP record layout (https://mcap.dev/spec): opcodes and the packers the writer uses.

Every record is ``opcode u8 | length u64 | body``; all integers little-endian; ``str`` is
``u32 length | utf-8``; ``bytes`` in Schema is ``u32 length | data``, in Chunk/Attachment
``u64 length | data``; maps are ``u32 byte length | entries``.
"""

from __future__ import annotations

import struct

__all__ = [
    "CHUNK",
    "MAGIC",
    "MSG",
    "OP",
    "RECORD_HEAD",
    "pack_bytes32",
    "pack_map_str",
    "pack_record",
    "pack_str",
]

MAGIC = b"\x89MCAP0\r\n"


class OP:
    """Record opcodes."""

    HEADER = 0x01
    FOOTER = 0x02
    SCHEMA = 0x03
    CHANNEL = 0x04
    MESSAGE = 0x05
    CHUNK = 0x06
    MESSAGE_INDEX = 0x07
    CHUNK_INDEX = 0x08
    ATTACHMENT = 0x09
    ATTACHMENT_INDEX = 0x0A
    STATISTICS = 0x0B
    METADATA = 0x0C
    METADATA_INDEX = 0x0D
    SUMMARY_OFFSET = 0x0E
    DATA_END = 0x0F


#: Bytes before every record's body: opcode u8, body length u64.
RECORD_HEAD = 9


class MSG:
    """The Message record: byte offsets from its opcode, and its fixed head as a struct."""

    OPCODE = 0
    LENGTH = 1  # u64: the body's length (the record is RECORD_HEAD + LENGTH bytes)
    CHANNEL = 9  # u16 channel id
    SEQUENCE = 11  # u32
    LOG_TIME = 15  # u64 ns
    PUBLISH_TIME = 23  # u64 ns
    PAYLOAD = 31  # the message data (CDR) runs from here to the record's end
    #: opcode, length, channel, sequence, log time, publish time (``HEAD.size == PAYLOAD``)
    HEAD = struct.Struct("<BQHIQQ")
    #: the least body length: channel, sequence and both times
    MIN_LENGTH = PAYLOAD - RECORD_HEAD


class CHUNK:
    """The Chunk record's fixed body head; the compression string and the records follow."""

    #: message start time, message end time, uncompressed size, uncompressed CRC-32
    HEAD = struct.Struct("<QQQI")


assert MSG.HEAD.size == MSG.PAYLOAD and MSG.HEAD.size - RECORD_HEAD == MSG.MIN_LENGTH == 22

_REC = struct.Struct("<BQ")
_U32 = struct.Struct("<I")


def pack_record(opcode: int, body: bytes) -> bytes:
    """One whole record: opcode, body length, body."""
    return _REC.pack(opcode, len(body)) + body


def pack_str(text: str) -> bytes:
    raw = text.encode("utf-8")
    return _U32.pack(len(raw)) + raw


def pack_bytes32(data: bytes) -> bytes:
    return _U32.pack(len(data)) + data


def pack_map_str(mapping: dict[str, str]) -> bytes:
    """``map<string, string>`` with entries in key order (deterministic output)."""
    body = b"".join(pack_str(k) + pack_str(v) for k, v in sorted(mapping.items()))
    return _U32.pack(len(body)) + body
