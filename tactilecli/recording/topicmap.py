"""Topic maps: which topic and which field of its messages feeds each stream of a Recording.

Built in: ``tactilecli`` (the toolkit's own convention), ``franka_ros2`` and ``franka_ros``.
User maps are YAML or TOML files validated against ``tactilecli/schemas/topic-map.schema.json``
(:data:`TOPIC_MAP_SCHEMA` is the same document), e.g.::

    name: my_lab
    audio: {topic: /contact_mic/audio}
    audio_info: {topic: /contact_mic/audio_info}
    wrench: {topic: /ft_sensor/wrench}                 # WrenchStamped
    velocity: {from: joints}                           # Panda kinematics from joint states
    joints: {topic: /joint_states}
    ep_event: {topic: /tactile/ep_event, required: false}

A ``field`` is a dotted path inside the message to the part that holds the stream: a
Wrench(Stamped), a Twist(Stamped), a JointState or a float64[6] array (wrench: fx fy fz tx ty tz;
velocity: vx vy vz wx wy wz). For joints given as plain arrays (ROS 1 ``FrankaState``), name
``position``/``velocity``/``effort`` fields instead.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from tactilecli.errors import TopicMapError
from tactilecli.recording.topics import TOPICS

__all__ = ["BUILTIN_MAPS", "TOPIC_MAP_SCHEMA", "StreamSource", "TopicMap", "load_topic_map"]

_SOURCE_PROPS = {
    "topic": {"type": "string", "pattern": "^/"},
    "field": {"type": "string", "pattern": "^[A-Za-z_][A-Za-z0-9_]*(\\.[A-Za-z_][A-Za-z0-9_]*)*$"},
    "required": {"type": "boolean"},
}

TOPIC_MAP_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://tactilecli.dev/schemas/topic-map.schema.json",
    "title": "tactilecli topic map",
    "description": "Which topic and field of a recording feeds each stream the toolkit reads.",
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "name": {"type": "string"},
        "base": {"enum": ["tactilecli", "franka_ros2", "franka_ros"]},
        "audio": {
            "type": "object",
            "additionalProperties": False,
            "required": ["topic"],
            "properties": {**_SOURCE_PROPS},
        },
        "audio_info": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                **_SOURCE_PROPS,
                "sample_rate": {"type": "integer", "minimum": 1},
                "channels": {"type": "integer", "minimum": 1, "maximum": 255},
            },
        },
        "wrench": {
            "type": "object",
            "additionalProperties": False,
            "required": ["topic"],
            "properties": {**_SOURCE_PROPS},
        },
        "velocity": {
            "type": "object",
            "additionalProperties": False,
            "properties": {**_SOURCE_PROPS, "from": {"enum": ["topic", "joints"]}},
        },
        "joints": {
            "type": "object",
            "additionalProperties": False,
            "required": ["topic"],
            "properties": {
                **_SOURCE_PROPS,
                "position": {"type": "string"},
                "velocity": {"type": "string"},
                "effort": {"type": "string"},
            },
        },
        "ep_event": {
            "type": "object",
            "additionalProperties": False,
            "required": ["topic"],
            "properties": {**_SOURCE_PROPS},
        },
    },
}


@dataclass(frozen=True)
class StreamSource:
    """One stream's source: ``topic``, dotted ``field`` inside its message ('' = the message)."""

    topic: str
    field: str = ""
    required: bool = True
    position: str = ""  # joints given as plain arrays: field names of q, dq, tau
    velocity: str = ""
    effort: str = ""


@dataclass(frozen=True)
class TopicMap:
    """Where each stream comes from. ``velocity_from_joints``: Panda kinematics from joints."""

    name: str
    audio: StreamSource | None = None
    audio_info: StreamSource | None = None
    sample_rate: int | None = None
    channels: int | None = None
    wrench: StreamSource | None = None
    velocity: StreamSource | None = None
    velocity_from_joints: bool = False
    joints: StreamSource | None = None
    ep_event: StreamSource | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    #: read when ``wrench``'s topic is not in a recording (the base-frame estimate of a driver
    #: that publishes no stiffness-frame one)
    wrench_fallback: StreamSource | None = None

    def topics(self) -> list[str]:
        out = []
        for src in (self.audio, self.audio_info, self.wrench, self.wrench_fallback, self.velocity, self.joints,
                    self.ep_event):
            if src is not None and src.topic not in out:
                out.append(src.topic)
        return out

    def resolve(self, topics: Any) -> TopicMap:
        """This map for a recording holding ``topics``: the wrench fallback replaces a missing wrench."""
        w, fb = self.wrench, self.wrench_fallback
        if w is not None and fb is not None and w.topic not in topics and fb.topic in topics:
            return replace(self, wrench=fb, wrench_fallback=None)
        return self


_FR2 = "/franka_robot_state_broadcaster/robot_state"
_FR1 = "/franka_state_controller/franka_states"
_AUDIO = StreamSource(TOPICS["audio"][0])
_AUDIO_INFO = StreamSource(TOPICS["audio_info"][0], required=False)
_EP = StreamSource(TOPICS["ep_event"][0], required=False)

BUILTIN_MAPS: dict[str, TopicMap] = {
    "tactilecli": TopicMap(
        name="tactilecli",
        audio=_AUDIO,
        audio_info=_AUDIO_INFO,
        # the stiffness-frame estimate (K_F_ext_hat_K, what franka_ros's F_ext publishes), else the
        # base-frame one (O_F_ext_hat_K) for drivers and files that have only that
        wrench=StreamSource(TOPICS["wrench_k"][0]),
        wrench_fallback=StreamSource(TOPICS["wrench"][0]),
        velocity=StreamSource(TOPICS["velocity"][0]),
        joints=StreamSource(TOPICS["joints"][0], required=False),
        ep_event=_EP,
    ),
    "franka_ros2": TopicMap(
        name="franka_ros2",
        audio=_AUDIO,
        audio_info=_AUDIO_INFO,
        wrench=StreamSource(_FR2, "o_f_ext_hat_k"),
        velocity_from_joints=True,
        joints=StreamSource(_FR2, "measured_joint_state"),
        ep_event=_EP,
    ),
    "franka_ros": TopicMap(
        name="franka_ros",
        audio=_AUDIO,
        audio_info=_AUDIO_INFO,
        wrench=StreamSource(_FR1, "O_F_ext_hat_K"),
        velocity_from_joints=True,
        joints=StreamSource(_FR1, position="q", velocity="dq", effort="tau_J"),
        ep_event=_EP,
    ),
}


def _validation_error(source: str, data: Any) -> None:
    import jsonschema

    validator = jsonschema.Draft202012Validator(TOPIC_MAP_SCHEMA)
    errors = sorted(validator.iter_errors(data), key=lambda e: list(e.absolute_path))
    if not errors:
        return
    err = errors[0]
    path = ".".join(str(p) for p in err.absolute_path)
    if err.validator == "additionalProperties":
        allowed = sorted(err.schema.get("properties", {}))
        extra = sorted(set(err.instance) - set(allowed))
        key = f"{path}.{extra[0]}" if path else extra[0]
        raise TopicMapError(f"{source}: unknown key {key!r} (expected one of: {', '.join(allowed)})")
    raise TopicMapError(f"{source}: key {path or '<top>'!r}: {err.message}")


def _source(d: dict[str, Any] | None, base: StreamSource | None) -> StreamSource | None:
    if d is None:
        return base
    merged: dict[str, Any] = (
        {}
        if base is None
        else {
            "topic": base.topic,
            "field": base.field,
            "required": base.required,
            "position": base.position,
            "velocity": base.velocity,
            "effort": base.effort,
        }
    )
    merged.update({k: v for k, v in d.items() if k in ("topic", "field", "required", "position", "velocity", "effort")})
    if "topic" in d and base is not None and d["topic"] != base.topic and "field" not in d:
        merged["field"] = ""
    if "topic" not in merged:
        return None
    return StreamSource(**merged)


def topic_map_from_dict(data: Any, source: str = "topic map") -> TopicMap:
    """Validate ``data`` (parsed YAML/TOML/JSON) and build a :class:`TopicMap`."""
    if not isinstance(data, dict):
        raise TopicMapError(f"{source}: expected a mapping of stream names to sources, got {type(data).__name__}")
    _validation_error(source, data)
    base = BUILTIN_MAPS[data.get("base", "tactilecli")]
    tm = replace(base, name=data.get("name", f"{source}"))
    audio_info = data.get("audio_info")
    velocity = data.get("velocity")
    vel_from_joints = base.velocity_from_joints
    vel_src = base.velocity
    if velocity is not None:
        mode = velocity.get("from", "topic" if "topic" in velocity else None)
        if mode == "joints":
            vel_from_joints, vel_src = True, None
        elif "topic" in velocity:
            vel_from_joints, vel_src = False, _source(velocity, None)
        else:
            raise TopicMapError(f"{source}: key 'velocity': expected a 'topic' or 'from: joints'")
    tm = replace(
        tm,
        audio=_source(data.get("audio"), base.audio),
        audio_info=base.audio_info
        if audio_info is None
        else (
            StreamSource(audio_info["topic"], audio_info.get("field", ""), audio_info.get("required", False))
            if "topic" in audio_info
            else None
        ),
        sample_rate=(audio_info or {}).get("sample_rate"),
        channels=(audio_info or {}).get("channels"),
        wrench=_source(data.get("wrench"), base.wrench),
        wrench_fallback=None if "wrench" in data else base.wrench_fallback,
        velocity=vel_src,
        velocity_from_joints=vel_from_joints,
        joints=_source(data.get("joints"), base.joints),
        ep_event=_source(data.get("ep_event"), base.ep_event),
    )
    if tm.velocity_from_joints and tm.joints is None:
        raise TopicMapError(f"{source}: key 'velocity': 'from: joints' needs a 'joints' source")
    if audio_info is not None and "topic" not in audio_info and (tm.sample_rate is None or tm.channels is None):
        raise TopicMapError(f"{source}: key 'audio_info': give a 'topic', or both 'sample_rate' and 'channels'")
    return tm


def load_topic_map(spec: str | Path | TopicMap | None) -> TopicMap:
    """A built-in name (``tactilecli``, ``franka_ros2``, ``franka_ros``), a TopicMap, or a file.

    Files: ``.yaml``/``.yml`` (``yaml.safe_load``), ``.toml`` or ``.json``.
    """
    if spec is None:
        return BUILTIN_MAPS["tactilecli"]
    if isinstance(spec, TopicMap):
        return spec
    text = str(spec)
    if text in BUILTIN_MAPS:
        return BUILTIN_MAPS[text]
    path = Path(text)
    if not path.is_file():
        raise TopicMapError(f"topic map {text!r}: not a built-in map ({', '.join(BUILTIN_MAPS)}) and no such file")
    try:
        raw = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise TopicMapError(f"{path}: cannot read topic map ({exc})") from exc
    suffix = path.suffix.lower()
    try:
        if suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(raw)
        elif suffix == ".toml":
            data = tomllib.loads(raw)
        elif suffix == ".json":
            data = json.loads(raw)
        else:
            raise TopicMapError(f"{path}: topic map suffix {suffix!r}: expected .yaml, .yml, .toml or .json")
    except TopicMapError:
        raise
    except Exception as exc:  # yaml.YAMLError, tomllib.TOMLDecodeError, json.JSONDecodeError
        raise TopicMapError(f"{path}: topic map does not parse ({exc})") from exc
    return topic_map_from_dict(data, str(path))
