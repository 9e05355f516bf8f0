"""tactilecli.recording: the toolkit's recording format, its writer and readers of user logs."""

from tactilecli.recording.inspect import inspect_recording
from tactilecli.recording.reader import iter_messages, read_recording
from tactilecli.recording.topicmap import BUILTIN_MAPS, StreamSource, TopicMap, load_topic_map
from tactilecli.recording.topics import TOPICS
from tactilecli.recording.types import AudioChunks, EpEvent, JointSeries, Recording, TimeSeries
from tactilecli.recording.writer import COMPRESSIONS, RecordingWriter

__all__ = [
    "BUILTIN_MAPS",
    "COMPRESSIONS",
    "TOPICS",
    "AudioChunks",
    "EpEvent",
    "JointSeries",
    "Recording",
    "RecordingWriter",
    "StreamSource",
    "TimeSeries",
    "TopicMap",
    "inspect_recording",
    "iter_messages",
    "load_topic_map",
    "read_recording",
]
