"""JSON documents on disk: read one and check its format field, write one atomically, plain values.

Every module that reads or writes a JSON file goes through here:

- :func:`read_json` parses a file; a missing, unreadable or malformed file is one error line of
  the caller's error class (``ConfigError`` unless told otherwise).
- :func:`read_doc` also checks the document's format field (``format`` or ``kind``):
  ``<path>: format 'x' (expected 'y')``.
- :func:`write_json` and :func:`write_text` write to ``<name>.partial-<pid>`` in the same
  folder, fsync it and ``os.replace`` it onto the final name, so a killed process leaves the
  previous file or the new one, never half of one. :func:`atomic_path` does the same for any
  writer that takes a path (Parquet, safetensors, PNG).
- :func:`to_jsonable` turns numpy scalars and arrays, paths, dataclasses, enums and NaN into
  plain JSON values.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tactilecli.errors import ConfigError, TactileError

__all__ = ["atomic_path", "partial_name", "read_doc", "read_json", "to_jsonable", "write_json", "write_text"]


def partial_name(path: Path) -> Path:
    """The temporary name a file is written under before it is renamed onto ``path``."""
    return path.with_name(f"{path.name}.partial-{os.getpid()}")


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success fsync it and rename it onto ``path``.

    The parent folder is created. On any error (Ctrl-C included) the temporary file is removed
    and ``path`` is left as it was.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_name(final)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(path: str | os.PathLike[str], doc: Any, *, sort_keys: bool = False) -> Path:
    """Write ``doc`` as indented JSON (and a final newline) to ``path`` atomically; return the path.

    ``doc`` is written as given: pass it through :func:`to_jsonable` first when it may hold numpy
    values, paths or dataclasses.
    """
    return write_text(path, json.dumps(doc, indent=2, sort_keys=sort_keys) + "\n")


def read_json(path: str | os.PathLike[str], *, error: type[TactileError] = ConfigError) -> Any:
    """Parse the JSON file at ``path``; any failure is one ``error`` line naming the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise error(f"{path}: missing") from exc
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not a JSON file (bytes at offset {exc.start} are not UTF-8)") from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from exc


def read_doc(path: str | os.PathLike[str], expected: str, *, field: str = "format",
             error: type[TactileError] = ConfigError) -> dict[str, Any]:
    """Read a JSON object whose ``field`` is ``expected``; otherwise one ``error`` line.

    The line reads ``<path>: format 'x' (expected 'y')``; a document that is not an object shows
    its JSON type's Python name in place of the field's value.
    """
    doc = read_json(path, error=error)
    if not isinstance(doc, dict) or doc.get(field) != expected:
        got = doc.get(field) if isinstance(doc, dict) else type(doc).__name__
        raise error(f"{path}: {field} {got!r} (expected {expected!r})")
    return doc


def to_jsonable(obj: Any, *, keep_nan: bool = False) -> Any:
    """Convert numpy scalars/arrays, Paths, dataclasses, enums and NaN into plain JSON values.

    A non-finite float becomes ``None`` (JSON has no NaN) unless ``keep_nan``, which leaves it
    for ``json.dumps`` to write as ``NaN``.
    """
    import numpy as np

    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(dataclasses.asdict(obj), keep_nan=keep_nan)
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v, keep_nan=keep_nan) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, keep_nan=keep_nan) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist(), keep_nan=keep_nan)
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item(), keep_nan=keep_nan)
    if isinstance(obj, float) and not math.isfinite(obj) and not keep_nan:
        return None
    if hasattr(obj, "value") and type(obj).__module__ != "builtins" and hasattr(type(obj), "__members__"):
        return obj.value
    return obj
