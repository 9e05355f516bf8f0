"""The adapter layer's protocols: a robot, a microphone, and what they publish.

A capture session (``tactilecli.drivers.session``) drives any :class:`Robot` and
:class:`Microphone` through an EP schedule and writes one recording as it goes. Nothing in the
session knows whether it talks to the synthetic world or to a real Franka.

Time: every timestamp is integer nanoseconds on the robot's clock (``Robot.clock_ns``), which is
the recording's time base. A microphone maps its capture times onto that clock.

Single writer: the session writes from one thread. While a procedure executes, the robot calls
the sink at its publishing rate (100 Hz); on each call the session drains whatever audio the
microphone has ready (``Microphone.read`` never blocks). A simulated pair therefore produces a
deterministic message order; a real pair produces the order of arrival.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["AudioBlock", "Microphone", "Procedure", "Robot", "StateSink"]


@dataclass(frozen=True)
class Procedure:
    """One step of an exploration schedule: an EP or a transit move.

    ``ep`` is an :class:`~tactilecli.labels.EP` value or ``"transit"``; ``params`` holds the
    sampled randomisation (``amplitude_deg``, ``period_s``, ``repetitions``, ``lift_m``,
    ``grasp_force_n``, ``slide_m``, ``duration_s``, ...), SI units, named with their unit.
    """

    ep: str
    index: int
    params: Mapping[str, float | int | str] = field(default_factory=dict)


@dataclass(frozen=True)
class AudioBlock:
    """A block of microphone samples.

    t_ns: capture time of the first sample on the robot's clock.
    samples: int16 array [shape=(n, channels)], interleaved on write.
    """

    t_ns: int
    samples: np.ndarray


class StateSink(Protocol):
    """Where a robot publishes its state while it moves (100 Hz)."""

    def joint_state(
        self,
        t_ns: int,
        names: Sequence[str],
        position: Sequence[float],
        velocity: Sequence[float],
        effort: Sequence[float],
    ) -> None: ...

    def wrench(self, t_ns: int, force: Sequence[float], torque: Sequence[float]) -> None: ...

    def twist(self, t_ns: int, linear: Sequence[float], angular: Sequence[float]) -> None: ...


@runtime_checkable
class Robot(Protocol):
    """A robot arm with a gripper holding the explored object."""

    name: str

    def connect(self) -> None:
        """Open the connection, set collision behaviour and limits. Raises DriverError."""

    def clock_ns(self) -> int:
        """Current time on the robot's clock, ns."""

    def check(self, procedure: Procedure) -> None:
        """Refuse (SafetyError) a procedure whose parameters exceed the limits, before moving."""

    def execute(self, procedure: Procedure, sink: StateSink) -> None:
        """Run one procedure to completion, publishing state to ``sink`` at 100 Hz."""

    def stop(self) -> None:
        """Stop any motion now (Ctrl-C)."""

    def close(self) -> None:
        """Release the connection."""

    def facts(self) -> Mapping[str, str]:
        """Driver facts recorded in the trial metadata (driver name, robot address, ...)."""


@runtime_checkable
class Microphone(Protocol):
    """One or more contact microphones sampled together."""

    sample_rate: int
    channels: int

    def start(self, clock_ns: int) -> None:
        """Start capturing; ``clock_ns`` is the robot clock now, for the offset estimate."""

    def read(self, until_ns: int | None = None) -> list[AudioBlock]:
        """Blocks ready now (never blocks); with ``until_ns`` none starting at or after it."""

    def stop(self) -> list[AudioBlock]:
        """Stop capturing and return the remaining blocks."""

    def facts(self) -> Mapping[str, str]:
        """Device facts for the trial metadata (device name, estimated clock offset, ...)."""
