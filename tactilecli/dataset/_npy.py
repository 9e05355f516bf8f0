"""Append rows to a ``.npy`` file whose first dimension is not known in advance.

The header is written with room to spare and rewritten with the final row count on close, so a
large array (the dataset's mel) is streamed to disk trial by trial in bounded memory. The
result is an ordinary version-1.0 ``.npy`` that ``np.load(..., mmap_mode="r")`` maps.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import BinaryIO

import numpy as np

__all__ = ["NpyAppender"]

_MAGIC = b"\x93NUMPY\x01\x00"
_HEADER_TOTAL = 256  # bytes, magic and length included; a multiple of 64 as the format asks


class NpyAppender:
    """``with NpyAppender(path, dtype, tail) as a: a.append(rows)`` -> array (n, *tail)."""

    def __init__(self, path: str | Path, dtype: np.dtype | str, tail: tuple[int, ...]) -> None:
        self.path = Path(path)
        self.dtype = np.dtype(dtype)
        self.tail = tuple(int(t) for t in tail)
        self.rows = 0
        self._f: BinaryIO | None = open(self.path, "wb")
        self._write_header(0)

    def _header(self, rows: int) -> bytes:
        shape = (rows, *self.tail)
        text = f"{{'descr': {self.dtype.str!r}, 'fortran_order': False, 'shape': {shape!r}, }}"
        room = _HEADER_TOTAL - len(_MAGIC) - 2 - 1
        if len(text) > room:
            raise ValueError(f"npy header for shape {shape} does not fit in {_HEADER_TOTAL} bytes")
        body = text.ljust(room) + "\n"
        return _MAGIC + struct.pack("<H", len(body)) + body.encode("latin1")

    def _write_header(self, rows: int) -> None:
        assert self._f is not None
        self._f.seek(0)
        self._f.write(self._header(rows))
        self._f.seek(0, 2)

    def append(self, rows: np.ndarray) -> None:
        assert self._f is not None
        a = np.ascontiguousarray(rows, dtype=self.dtype)
        if tuple(a.shape[1:]) != self.tail:
            raise ValueError(f"rows of shape {a.shape[1:]} appended to an array of rows {self.tail}")
        self._f.write(a.tobytes() if a.size < (1 << 24) else a.data.cast("B"))
        self.rows += a.shape[0]

    def append_file(self, path: str | Path, *, block_rows: int = 256) -> int:
        """Append the rows of another ``.npy`` (memory-mapped, copied block by block)."""
        src = np.load(path, mmap_mode="r", allow_pickle=False)
        for r0 in range(0, src.shape[0], block_rows):
            self.append(np.asarray(src[r0:r0 + block_rows]))
        n = int(src.shape[0])
        del src
        return n

    def close(self) -> None:
        if self._f is None:
            return
        self._write_header(self.rows)
        self._f.close()
        self._f = None

    def __enter__(self) -> NpyAppender:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
