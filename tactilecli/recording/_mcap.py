"""MCAP record layout (https://mcap.dev/spec): opcodes and the packers the writer uses.

Every record is ``opcode u8 | length u64 | body``; all integers little-endian; ``str`` is
``u32 length | utf-8``; ``bytes`` in Schema is ``u32 length | data``, in Chunk/Attachment
``u64 length | data``; maps are ``u32 byte length | entries``.
"""

from __future__ import annotations

import struct

__all__ = [
    "MAGIC",
    "OP",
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
