"""One configuration API for both halves: validated dataclasses and ``section.field=value`` overrides.

A configuration is a root dataclass whose dataclass-typed fields are its sections: the
representation's ``RepConfig`` (``model``, ``training``; :mod:`tactilecli.train.config`), the
policy's ``PolicyConfig`` (``model``, ``train``; :mod:`tactilecli.policy.act.configuration`).
Each section is a dataclass whose fields are documented in an ``Args:`` block (LeRobot's
configuration classes) and whose ``__post_init__`` checks ranges and cross-field rules.

- :func:`parse_sets`: the CLI's repeatable ``--set section.field=value`` -> ``{"section.field": value}``
  (the value read as JSON, else kept as text), for every command that takes ``--set``.
- :func:`flatten_overrides`: ``{"model": {"k": 9}}`` and ``{"model.k": 9}`` -> ``{"model.k": 9}``.
- :func:`apply_overrides`: sets each override in a preset's nested dict, checked against the
  root's sections and fields and coerced to the field's type (:func:`coerce`).
- :func:`from_dict` / :func:`to_dict`: a dataclass tree from / to plain JSON values (tuples as
  lists, enums as their values); an unknown field is a :class:`~tactilecli.errors.ConfigError`.

Every bad override is one ``ConfigError`` line naming the key, the value and what was expected::

    override 'model.kk': unknown model field (expected one of cnn_kernel, cnn_widths, ...)
    model.k='many': expected an integer

No torch here: the CLI imports this for ``--help``.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import json
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, TypeVar

from tactilecli.errors import ConfigError

__all__ = [
    "apply_overrides",
    "coerce",
    "flatten_overrides",
    "from_dict",
    "parse_sets",
    "sections",
    "to_dict",
    "undocumented_fields",
]

T = TypeVar("T")

_TRUE = ("true", "yes", "on", "1")
_FALSE = ("false", "no", "off", "0")


def parse_sets(items: Sequence[str]) -> dict[str, Any]:
    """``["model.k=9", "training.lr=1e-3"]`` -> ``{"model.k": 9, "training.lr": 0.001}``.

    Each item is split at its first ``=``; the value is read as JSON (``9``, ``true``,
    ``[16, 32]``, ``null``), else kept as text (``model.norm=group``). The names are checked
    when the overrides are applied (:func:`apply_overrides`), against the configuration.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {item!r}: expected section.field=value (e.g. model.k=9)")
        try:
            out[key.strip()] = json.loads(raw)
        except json.JSONDecodeError:
            out[key.strip()] = raw
    return out


def flatten_overrides(overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """Dotted keys: a section's mapping (``{"model": {"k": 9}}``) becomes ``model.k``; dotted
    keys and bare names pass through. An empty section mapping is kept as ``{"model": {}}`` so
    that its name is still checked."""
    out: dict[str, Any] = {}
    for key, value in (overrides or {}).items():
        if "." not in key and isinstance(value, Mapping):
            if not value:
                out[key] = {}
            for name, v in value.items():
                out[f"{key}.{name}"] = v
        else:
            out[key] = value
    return out


@functools.cache
def _hints(cls: Any) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def sections(root: type) -> dict[str, type]:
    """The dataclass-typed fields of ``root``: section name -> section class."""
    hints = _hints(root)
    return {f.name: hints[f.name] for f in dataclasses.fields(root)
            if isinstance(hints[f.name], type) and dataclasses.is_dataclass(hints[f.name])}


def apply_overrides(
    root: type,
    spec: dict[str, dict[str, Any]],
    overrides: Mapping[str, Any] | None,
    *,
    default_section: str | None = None,
) -> set[str]:
    """Set each of ``overrides`` (see :func:`flatten_overrides`) in ``spec`` (section -> field ->
    value, e.g. a preset), checked against the sections of ``root`` and coerced to each field's
    type. ``default_section`` is the section a bare field name belongs to (the representation's
    ``training``: ``epochs=5`` is ``training.epochs=5``); without it a bare name is an error.
    Returns the dotted keys that were set."""
    known = sections(root)
    explicit: set[str] = set()
    for key, value in flatten_overrides(overrides).items():
        section, dot, name = key.partition(".")
        if not dot:
            if isinstance(value, Mapping) and not value:
                section, name = key, ""
            elif default_section is None:
                raise ConfigError(f"override {key!r}: expected section.field (section one of {', '.join(known)})")
            else:
                section, name = default_section, key
        if section not in known:
            raise ConfigError(f"override {key!r}: unknown section {section!r} (expected one of {', '.join(known)})")
        if not name:
            continue
        cls = known[section]
        names = [f.name for f in dataclasses.fields(cls) if f.init]
        if name not in names:
            raise ConfigError(f"override {key!r}: unknown {section} field (expected one of {', '.join(sorted(names))})")
        spec.setdefault(section, {})[name] = coerce(f"{section}.{name}", value, _hints(cls)[name])
        explicit.add(f"{section}.{name}")
    return explicit


def _describe(tp: Any) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return " or ".join("null" if a is type(None) else _describe(a) for a in args)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return "one of " + ", ".join(str(m.value) for m in tp)
    if origin in (tuple, list):
        plural = {bool: "flags", int: "integers", float: "numbers", str: "strings"}
        if origin is tuple and args and args[-1] is not Ellipsis:
            return f"a list of {len(args)} {plural.get(args[0], 'values')}"
        return f"a list of {plural.get(args[0], 'values') if args else 'values'}"
    if origin is dict or tp is dict:
        return "a JSON object"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(tp, str(tp))


def coerce(key: str, value: Any, tp: Any) -> Any:
    """``value`` as the type ``tp`` of field ``key``, or a ConfigError ``key=value: expected ...``.

    Text (from ``--set``) is read for the type: ``true``/``false`` for a flag, a number, a JSON
    list or a comma list (``16,32``) for a tuple, ``null`` for an optional field, an enum's value.
    An integer is a valid number; a number is an integer only when it is whole.
    """
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    bad = ConfigError(f"{key}={value!r}: expected {_describe(tp)}")
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if type(None) in args and (value is None or (isinstance(value, str) and value.strip().lower() in ("null", "none"))):
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return coerce(key, value, a)
            except ConfigError:
                pass
        raise bad
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if isinstance(value, Mapping):
            return from_dict(tp, value, prefix=f"{key}.")
        raise bad
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        try:
            return tp(value)
        except ValueError:
            raise bad from None
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in _TRUE + _FALSE:
            return value.strip().lower() in _TRUE
        raise bad
    if tp is int:
        if isinstance(value, bool):
            raise bad
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str):
            try:
                return int(value.strip())
            except ValueError:
                raise bad from None
        raise bad
    if tp is float:
        if isinstance(value, bool):
            raise bad
        if isinstance(value, (int, float)):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value.strip())
            except ValueError:
                raise bad from None
        raise bad
    if tp is str:
        if isinstance(value, str):
            return value
        if isinstance(value, enum.Enum) and isinstance(value.value, str):
            return value.value
        raise bad
    if origin in (tuple, list):
        items = value
        if isinstance(value, str):
            try:
                items = json.loads(value)
            except json.JSONDecodeError:
                items = [v.strip() for v in value.split(",") if v.strip()]
        if not isinstance(items, (list, tuple)):
            raise bad
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(items) != len(args):
                raise bad
            return tuple(coerce(key, v, a) for v, a in zip(items, args))
        elem = args[0] if args else Any
        out = [coerce(key, v, elem) for v in items]
        return tuple(out) if origin is tuple else out
    if origin is dict or tp is dict:
        if isinstance(value, str):
            try:
                value = json.loads(value)
            except json.JSONDecodeError:
                raise bad from None
        if not isinstance(value, Mapping):
            raise bad
        return dict(value)
    return value


def from_dict(cls: type[T], doc: Any, *, source: str | None = None, prefix: str = "") -> T:
    """An instance of the dataclass ``cls`` from plain values (nested sections from mappings);
    a missing field takes its default. An unknown field, or a value of the wrong type, is one
    ConfigError line (prefixed by ``source``, e.g. the file); range checks are the class's own
    ``__post_init__``."""
    where = f"{source}: " if source else ""
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{where}{prefix.rstrip('.') or cls.__name__}: expected a JSON object, got {type(doc).__name__}")
    names = [f.name for f in dataclasses.fields(cls) if f.init]  # type: ignore[arg-type]  # cls is a dataclass (T is unbounded)
    unknown = sorted(set(doc) - set(names))
    if unknown:
        raise ConfigError(f"{where}unknown key(s) {', '.join(prefix + k for k in unknown)} "
                          f"(expected fields of {cls.__name__}: {', '.join(sorted(names))})")
    hints = _hints(typing.cast(Any, cls))
    try:
        kwargs = {name: coerce(prefix + name, value, hints[name]) for name, value in doc.items()}
    except ConfigError as exc:
        raise ConfigError(f"{where}{exc}") from None
    return cls(**kwargs)


def to_dict(obj: Any) -> Any:
    """Plain JSON values of a dataclass tree: sections as objects, tuples as lists, enums as values
    (the field order of the classes, as ``dataclasses.asdict``)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, Mapping):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def undocumented_fields(cls: type) -> list[str]:
    """Fields of ``cls`` its docstring's ``Args:`` block does not list (``name:`` at the start of a line)."""
    doc = cls.__doc__ or ""
    _, found, block = doc.partition("Args:")
    listed = set()
    if found:
        for line in block.splitlines():
            head = line.strip().split(":", 1)[0]
            if ":" in line.strip() and head.replace("_", "").isalnum():
                listed.add(head)
    return [f.name for f in dataclasses.fields(cls) if f.name not in listed]
