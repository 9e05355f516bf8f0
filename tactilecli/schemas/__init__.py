"""The toolkit's JSON Schemas and its ROS 2 message package, shipped inside the package.

Files (package data of ``tactilecli.schemas``, so an installed wheel has them too)::

    benchmark.schema.json            DIR/benchmark.json of `tactilecli world benchmark`
    dataset-manifest.schema.json     DATASET/manifest.json (checked when a store is written or read)
    metrics.schema.json              the JSON result documents (train-rep, evaluate, decode, ...)
    object-spec.schema.json          an object of the world's catalogue
    recording-metadata.schema.json   the tactilecli.* MCAP metadata records
    topic-map.schema.json            user topic maps (YAML / TOML)
    tactilecli_msgs/                 ROS 2 package of the toolkit's own message types
      package.xml                    (`colcon build` makes a tactilecli_msgs package of it)
      msg/EpEvent.msg

Found through :mod:`importlib.resources`, never through the repository's layout. A file that is
not there is an error (one line naming it), never a silent skip.
"""

from __future__ import annotations

import json
from importlib.resources import files
from importlib.resources.abc import Traversable
from typing import Any

from tactilecli.errors import TactileError

__all__ = ["SCHEMA_NAMES", "load_schema", "msg_definition", "read_text", "resource"]

#: Every JSON Schema shipped, by name (the file is ``<name>.schema.json``).
SCHEMA_NAMES: tuple[str, ...] = (
    "benchmark", "dataset-manifest", "metrics", "object-spec", "recording-metadata", "topic-map",
)


def resource(relpath: str) -> Traversable:
    """The packaged file at ``relpath`` (``/``-separated, relative to ``tactilecli/schemas/``)."""
    return files(__name__).joinpath(*relpath.split("/"))


def read_text(relpath: str, *, error: type[TactileError] = TactileError) -> str:
    """Text of a packaged file; ``error`` (a TactileError class) when the installation lacks it."""
    res = resource(relpath)
    if not res.is_file():
        raise error(f"{relpath}: not found in the installed tactilecli package ({files(__name__)}); "
                    "expected the package data tactilecli/schemas/ (reinstall tactilecli)")
    return res.read_text(encoding="utf-8")


def load_schema(name: str, *, error: type[TactileError] = TactileError) -> dict[str, Any]:
    """The JSON Schema ``name`` (``"dataset-manifest"`` or ``"dataset-manifest.schema.json"``)."""
    relpath = name if name.endswith(".schema.json") else f"{name}.schema.json"
    text = read_text(relpath, error=error)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{resource(relpath)}: not valid JSON (line {exc.lineno}: {exc.msg})") from exc
    if not isinstance(doc, dict):
        raise error(f"{resource(relpath)}: a {type(doc).__name__}, expected a JSON Schema object")
    return doc


def msg_definition(msgtype: str, *, error: type[TactileError] = TactileError) -> str:
    """The .msg text of one of the toolkit's own types, e.g. ``"tactilecli_msgs/msg/EpEvent"``."""
    return read_text(f"{msgtype}.msg", error=error)
