"""The MCAP metadata records a toolkit recording carries, and their JSON Schema.

``tactilecli.object``: object facts (``object_id``; labels per property axis ``content``,
``fill``, ``material``, ``rigidity``; anything else, e.g. geometry, as JSON strings).
``tactilecli.trial``: ``trial_id``, ``driver``, ``seed``, ``placement`` (JSON), ``ep_schedule``
(JSON list), ``format_version``. ``tactilecli.trial_end``, written when the capture stops:
``status`` (complete | interrupted | failed), ``last_stamp_ns``, ``procedures_done``,
``procedures_total``, ``stopped_in`` (the procedure running at the stop), ``reason``; a
recording whose capture was killed has none. MCAP metadata maps strings to strings, so every value is a
string. :data:`METADATA_SCHEMA` equals ``tactilecli/schemas/recording-metadata.schema.json``
(package data, :func:`tactilecli.schemas.load_schema`; a test keeps them equal).
"""

from __future__ import annotations

import json
from typing import Any

from tactilecli.errors import RecordingError
from tactilecli.labels import AXIS_CLASSES

__all__ = ["FORMAT_VERSION", "METADATA_SCHEMA", "TRIAL_END_STATUSES", "validate_metadata"]

FORMAT_VERSION = "1"
#: ``tactilecli.trial_end`` ``status`` values: how the capture ended.
TRIAL_END_STATUSES = ("complete", "interrupted", "failed")

_JSON_STRING = {"type": "string", "contentMediaType": "application/json"}

METADATA_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://tactilecli.dev/schemas/recording-metadata.schema.json",
    "title": "tactilecli recording metadata records",
    "description": "MCAP metadata records of a tactilecli recording, by record name; all values are strings.",
    "type": "object",
    "additionalProperties": {"type": "object", "additionalProperties": {"type": "string"}},
    "properties": {
        "tactilecli.object": {
            "type": "object",
            "required": ["object_id"],
            "additionalProperties": {"type": "string"},
            "properties": {
                "object_id": {"type": "string", "minLength": 1},
                **{axis: {"enum": list(classes)} for axis, classes in AXIS_CLASSES.items()},
                "name": {"type": "string"},
                "geometry": _JSON_STRING,
            },
        },
        "tactilecli.trial": {
            "type": "object",
            "required": ["trial_id"],
            "additionalProperties": {"type": "string"},
            "properties": {
                "trial_id": {"type": "string", "minLength": 1},
                "driver": {"type": "string"},
                "seed": {"type": "string", "pattern": "^-?[0-9]+$"},
                "placement": _JSON_STRING,
                "ep_schedule": _JSON_STRING,
                "format_version": {"type": "string", "pattern": "^[0-9]+$"},
            },
        },
        "tactilecli.trial_end": {
            "type": "object",
            "required": ["status", "last_stamp_ns"],
            "additionalProperties": {"type": "string"},
            "properties": {
                "status": {"enum": list(TRIAL_END_STATUSES)},
                "last_stamp_ns": {"type": "string", "pattern": "^[0-9]+$"},
                "procedures_done": {"type": "string", "pattern": "^[0-9]+$"},
                "procedures_total": {"type": "string", "pattern": "^[0-9]+$"},
                "stopped_in": {"type": "string"},
                "reason": {"type": "string"},
            },
        },
    },
}

_JSON_KEYS = {"tactilecli.object": ("geometry",), "tactilecli.trial": ("placement", "ep_schedule")}


def validate_metadata(name: str, data: dict[str, str]) -> None:
    """Check one record against :data:`METADATA_SCHEMA`; RecordingError names the bad key."""
    import jsonschema

    schema = METADATA_SCHEMA["properties"].get(name, METADATA_SCHEMA["additionalProperties"])
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        err = errors[0]
        key = ".".join(str(p) for p in err.absolute_path) or "<record>"
        raise RecordingError(f"metadata {name!r} key {key!r}: {err.message}")
    for key in _JSON_KEYS.get(name, ()):
        if key in data:
            try:
                json.loads(data[key])
            except json.JSONDecodeError as exc:
                raise RecordingError(f"metadata {name!r} key {key!r}: expected a JSON string ({exc})") from exc
