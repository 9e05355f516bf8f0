"""ROS 2 message definitions the toolkit writes, and the type store that knows them.

Schemas in a recording carry the full concatenated definition (``ros2msg`` encoding: the main
type, then each dependency after a ``====`` separator line and ``MSG: pkg/Name``), so rosbags'
``AnyReader`` and ``mcap-ros2-support`` decode them with no ROS install and no plugin.

The toolkit's own type ``tactilecli_msgs/msg/EpEvent`` lives in
``tactilecli/schemas/tactilecli_msgs/msg/EpEvent.msg`` (package data,
:func:`tactilecli.schemas.msg_definition`); :data:`EP_EVENT_MSG` is the same text (a test keeps them
equal). ``audio_common_msgs`` follows the ``ros-drivers/audio_common`` package.
"""

from __future__ import annotations

import functools
from typing import Any

__all__ = [
    "AUDIO_DATA_MSG",
    "AUDIO_DATA_STAMPED_MSG",
    "AUDIO_INFO_MSG",
    "EP_EVENT_MSG",
    "EXTRA_TYPES",
    "schema_text",
    "typestore",
]

EP_EVENT_MSG = """\
# Begin or end of one exploratory procedure (EP) in a tactile exploration trial.
# Published on /tactile/ep_event, once when an EP starts and once when it ends.

# stamp: time of the event on the recording clock; frame_id: unused (empty).
std_msgs/Header header

# EP name: swing shake tap_table tap_cavity squeeze slide (anything else is transit).
string ep

# "begin" or "end".
string kind

# Position of this EP in the trial's schedule, 0-based; begin and end of one EP share it.
uint32 index

# The EP's parameters as one JSON object, e.g. {"amplitude_deg": 24.1, "duration_s": 6.0}.
string params_json
"""

AUDIO_DATA_MSG = "uint8[] data\n"

AUDIO_DATA_STAMPED_MSG = "std_msgs/Header header\naudio_common_msgs/AudioData audio\n"

AUDIO_INFO_MSG = """\
# Number of channels
uint8 channels
# Sampling rate [Hz]
uint32 sample_rate
# Audio format (e.g. S16LE)
string sample_format
# Amount of audio data per second [bits/s]
uint32 bitrate
# Audio coding format (e.g. WAVE, MP3)
string coding_format
"""

#: Types outside the standard ROS 2 Humble store: name -> .msg text.
EXTRA_TYPES: dict[str, str] = {
    "audio_common_msgs/msg/AudioData": AUDIO_DATA_MSG,
    "audio_common_msgs/msg/AudioDataStamped": AUDIO_DATA_STAMPED_MSG,
    "audio_common_msgs/msg/AudioInfo": AUDIO_INFO_MSG,
    "tactilecli_msgs/msg/EpEvent": EP_EVENT_MSG,
}


@functools.cache
def typestore() -> Any:
    """A rosbags type store: ROS 2 Humble plus :data:`EXTRA_TYPES` (built once)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name, text in EXTRA_TYPES.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def _short(name: str) -> str:
    """``pkg/msg/Name`` -> ``pkg/Name`` (the form ``MSG:`` lines and field types use)."""
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) == 3 else name


def _deps(name: str, seen: list[str]) -> None:
    store = typestore()
    fields = store.fielddefs[name][1]
    for _fname, desc in fields:
        for sub in _nested_names(desc):
            if sub not in seen:
                seen.append(sub)
                _deps(sub, seen)


def _nested_names(desc: Any) -> list[str]:
    # rosbags field descriptors: (Nodetype, payload); NAME=2, ARRAY=3, SEQUENCE=4 wrap an inner one.
    node, payload = desc
    if int(node) == 2:
        return [payload]
    if int(node) in (3, 4):
        return _nested_names(payload[0])
    return []


@functools.cache
def schema_text(name: str) -> str:
    """The full concatenated ``ros2msg`` definition of ``name`` (``pkg/msg/Name``).

    Raises KeyError for a type the store does not know.
    """
    store = typestore()
    if name not in store.fielddefs:
        raise KeyError(name)
    main = EXTRA_TYPES.get(name)
    if main is None:
        text, _ = store.generate_msgdef(name, ros_version=2)
        return str(text)
    seen: list[str] = []
    _deps(name, seen)
    parts = [main.rstrip("\n") + "\n"]
    for dep in seen:
        dep_text = EXTRA_TYPES.get(dep)
        if dep_text is None:
            full, _ = store.generate_msgdef(dep, ros_version=2)
            dep_text = str(full).split("=" * 80)[0]
        parts.append("=" * 80 + f"\nMSG: {_short(dep)}\n" + dep_text.rstrip("\n") + "\n")
    return "".join(parts)
