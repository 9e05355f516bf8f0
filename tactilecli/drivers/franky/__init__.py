"""The Franka hardware adapter on franky (libfranka): robot driver, embedded franky-sim, factory.

``make_franky_driver(robot_host, mic, config)`` is what the driver registry calls for
``tactilecli capture --driver franky --robot HOST --mic MIC --driver-config FILE``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from tactilecli.drivers.base import Microphone, Robot
from tactilecli.drivers.franky.config import FrankyConfig
from tactilecli.drivers.franky.robot import FrankyRobot
from tactilecli.errors import ConfigError

__all__ = ["FrankyConfig", "FrankyRobot", "make_franky_driver", "make_microphone"]


def make_microphone(mic: str | None, audio: Mapping[str, Any] | None = None, *,
                    clock: Callable[[], int] | None = None) -> Microphone:
    """``--mic``: ``wav:PATH`` (a WAV played back), a device index, a name substring, or ``default``.

    ``audio`` (driver config section): ``channels`` (default 2, one per fingertip),
    ``sample_rate`` (44100), ``loop`` (WAV playback loops, default true). ``clock``: what paces
    a WAV (the robot's clock; the host clock without it).
    """
    from tactilecli.drivers.audio_devices import SAMPLE_RATE, SoundDeviceMicrophone, WavMicrophone

    audio = dict(audio or {})
    bad = sorted(set(audio) - {"channels", "sample_rate", "loop"})
    if bad:
        raise ConfigError(f"audio.{bad[0]}: unknown key (expected channels, sample_rate, loop)")
    channels = audio.get("channels", 2)
    rate = audio.get("sample_rate", SAMPLE_RATE)
    if isinstance(channels, bool) or not isinstance(channels, int) or not 1 <= channels <= 32:
        raise ConfigError(f"audio.channels: {channels!r} (expected an integer 1..32)")
    if isinstance(rate, bool) or not isinstance(rate, int) or not 8000 <= rate <= 192000:
        raise ConfigError(f"audio.sample_rate: {rate!r} (expected an integer in Hz, e.g. 44100)")
    spec = (mic or "default").strip()
    if spec.startswith("wav:"):
        return WavMicrophone(spec[4:], loop=bool(audio.get("loop", True)), clock=clock)
    return SoundDeviceMicrophone(spec, channels=channels, sample_rate=rate)


def make_franky_driver(robot_host: str, mic: str, config: Mapping[str, Any] | None) -> tuple[Robot, Microphone]:
    """A franky robot at ``robot_host`` and the microphones named by ``mic``.

    With ``"world": true`` (the capture's ``--object``) or a ``world`` section (``{"object":
    {object_id, material, rigidity, content, fill}, "seed": 0}``) the robot is a
    :class:`~tactilecli.drivers.franky.world.WorldAugmentedRobot` (for franky-sim) and
    ``--mic world`` (or ``default``) hears the world's object. Nothing connects here: the
    capture session calls ``robot.connect()`` and ``microphone.start()``. Raises ConfigError
    for a bad configuration.
    """
    cfg = FrankyConfig.from_dict(config)
    robot = FrankyRobot(robot_host, cfg)
    if "world" in cfg.extra:  # franky-sim + the synthetic world's object (docs/hardware.md)
        from tactilecli.drivers.franky.world import WorldAugmentedRobot, world_object

        obj, seed = world_object(cfg.extra)
        aug = WorldAugmentedRobot(robot, obj, seed=seed)
        if mic in (None, "", "default", "world"):
            return aug, aug.microphone
        return aug, make_microphone(mic, cfg.extra.get("audio"), clock=robot.clock_ns)
    microphone = make_microphone(mic, cfg.extra.get("audio"), clock=robot.clock_ns)
    return robot, microphone
