"""Compiled (numba) kernels of the MCAP reader: locate messages and write streams into arrays.

These kernels do what the numpy path in ``_scan`` and ``_decode`` does, in one compiled loop
each instead of a chain of whole-array numpy operations:

* :func:`locate` walks the Message records of every chunk of one buffer and lists each
  message's offset and channel; :func:`check_index` then checks the chunks' Message Index
  records against what was walked;
* :func:`vector6`, :func:`joints` and :func:`audio` check every record of one channel against
  the layout of its first record and copy the fields straight into the final arrays.

Each kernel either succeeds, with exactly the bytes the numpy path produces, or reports that
the input is not the plain case (a record of another kind inside a chunk, a layout that
changes, damage of any sort): the caller then runs the numpy path, which gives the canonical
result or error. So both paths agree byte for byte, which tests/recording checks by running
every reader test on both.

``TACTILECLI_NO_NUMBA=1`` (or numba missing) selects the numpy path; :func:`enabled` is read
at each call. Kernels are compiled on first use and cached on disk (numba ``cache=True``, in
``__pycache__`` beside this file or, where that is read-only, numba's user cache folder).
"""

from __future__ import annotations

import os
import sys
from typing import Any

__all__ = ["enabled", "kernels"]

_KERNELS: Any = None
_FAILED = False


def enabled() -> bool:
    """True when the compiled path is selected and numba imports (little-endian hosts only)."""
    if os.environ.get("TACTILECLI_NO_NUMBA", "").strip().lower() not in ("", "0", "false", "no"):
        return False
    if sys.byteorder != "little":
        return False
    return kernels() is not None


def kernels() -> Any:
    """The compiled kernels (the ``_kernels`` module), or None without numba."""
    global _KERNELS, _FAILED
    if _KERNELS is None and not _FAILED:
        try:
            from tactilecli.recording import _kernels

            _KERNELS = _kernels
        except ImportError:
            _FAILED = True
    return _KERNELS
