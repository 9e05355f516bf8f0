"""Generic messages: plain dicts <-> rosbags message objects, for any type a type store knows.

Used by ``RecordingWriter.write_message`` (dict -> CDR) and by the reader's fallback path
(CDR -> rosbags object -> values).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tactilecli.errors import RecordingError

__all__ = ["build_message", "to_plain"]

# rosbags Nodetype values.
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4

_NUMPY_DTYPES = {
    "bool": np.bool_,
    "int8": np.int8,
    "uint8": np.uint8,
    "byte": np.uint8,
    "char": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


def _default(store: Any, desc: Any) -> Any:
    node, payload = desc
    node = int(node)
    if node == _BASE:
        typ = payload[0]
        if typ == "string":
            return ""
        if typ == "bool":
            return False
        return 0.0 if typ.startswith("float") else 0
    if node == _NAME:
        return build_message(store, payload, {}, where=payload)
    if node == _ARRAY:
        inner, n = payload
        if int(inner[0]) == _BASE and inner[1][0] in _NUMPY_DTYPES:
            return np.zeros(n, dtype=_NUMPY_DTYPES[inner[1][0]])
        return [_default(store, inner) for _ in range(n)]
    inner = payload[0]
    if int(inner[0]) == _BASE and inner[1][0] in _NUMPY_DTYPES:
        return np.zeros(0, dtype=_NUMPY_DTYPES[inner[1][0]])
    return []


def _convert(store: Any, desc: Any, value: Any, where: str) -> Any:
    node, payload = desc
    node = int(node)
    if node == _BASE:
        return value
    if node == _NAME:
        if not isinstance(value, dict):
            raise RecordingError(f"message field {where}: expected a dict for {payload}, got {type(value).__name__}")
        return build_message(store, payload, value, where=where)
    inner = payload[0]
    if int(inner[0]) == _BASE and inner[1][0] in _NUMPY_DTYPES:
        arr: np.ndarray = np.asarray(value, dtype=_NUMPY_DTYPES[inner[1][0]]).reshape(-1)
        if node == _ARRAY and arr.shape[0] != payload[1]:
            raise RecordingError(f"message field {where}: expected {payload[1]} values, got {arr.shape[0]}")
        return arr
    return [_convert(store, inner, v, f"{where}[{i}]") for i, v in enumerate(value)]


def build_message(store: Any, typename: str, values: dict[str, Any], *, where: str = "") -> Any:
    """A rosbags message object of ``typename`` from ``values``; missing fields get defaults.

    Raises RecordingError naming an unknown field.
    """
    fields = store.fielddefs[typename][1]
    known = {name for name, _ in fields}
    for key in values:
        if key not in known:
            raise RecordingError(
                f"message field {where + '.' if where else ''}{key}: not a field of {typename} "
                f"(fields: {', '.join(sorted(known))})"
            )
    kwargs = {}
    for name, desc in fields:
        sub = f"{where}.{name}" if where else name
        kwargs[name] = _convert(store, desc, values[name], sub) if name in values else _default(store, desc)
    return store.types[typename](**kwargs)


def to_plain(obj: Any) -> Any:
    """A rosbags message object -> nested dicts/lists/ndarrays (``__msgtype__`` dropped)."""
    if hasattr(obj, "__dataclass_fields__"):
        return {k: to_plain(getattr(obj, k)) for k in obj.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(obj, list):
        return [to_plain(v) for v in obj]
    return obj
