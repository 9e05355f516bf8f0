"""The toolkit's one error tree.

Every error a user can cause with bad input is a :class:`TactileError`. The CLI catches it once
and prints ``str(error)`` as one red line, exit code 1. Messages name the file (or option), the
value at fault and what was expected: ``"trial.mcap: chunk at offset 4096: CRC mismatch
(stored 0x1234abcd, computed 0x9f00aa01)"``.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "CorruptRecordingError",
    "DatasetError",
    "DriverError",
    "ModelError",
    "RecordingError",
    "SafetyError",
    "TactileError",
    "Terminated",
    "TopicMapError",
]


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, a job scheduler's stop, a container shutdown), raised in the main thread
    by the CLI's handler. It is a ``KeyboardInterrupt``, so every path that finalises a file on
    Ctrl-C finalises it on SIGTERM too; the CLI exits 143 (128 + 15)."""


class TactileError(Exception):
    """Base of every error the toolkit raises for bad input or a failed operation."""


class RecordingError(TactileError):
    """A recording cannot be read or written (missing topic, bad message, wrong format)."""


class CorruptRecordingError(RecordingError):
    """A recording's bytes are damaged (CRC mismatch, bad magic, impossible record length)."""


class TopicMapError(RecordingError):
    """A topic map is invalid (unknown key, wrong type, topic not in the recording)."""


class DatasetError(TactileError):
    """A dataset store is missing, incomplete or inconsistent."""


class ConfigError(TactileError):
    """A configuration value or option is invalid."""


class DriverError(TactileError):
    """A robot or microphone driver failed (connection, device, motion)."""


class SafetyError(DriverError):
    """A motion was refused before it started because it would exceed a safety limit."""


class ModelError(TactileError):
    """A model run or checkpoint is missing, incomplete or incompatible."""
