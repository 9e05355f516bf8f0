"""Microphones: contact microphones through sounddevice (PortAudio), and a WAV file played back.

Both implement :class:`tactilecli.drivers.base.Microphone`: int16 blocks of ``block`` frames
(1024, the recording's audio message size), stamped on the robot's clock.

Clock mapping (:class:`SoundDeviceMicrophone`): ``start(clock_ns)`` receives the robot clock at
that moment; the host's monotonic clock is read at the same moment, so
``offset_ns = clock_ns - host_ns``. PortAudio reports each callback's ADC time on the stream
clock; the stream clock is tied to the host clock once, at the first callback. A block's stamp
is the first block's mapped ADC time plus its sample index / sample rate (sample counting, so
stamps never jitter); the drift between counted and reported ADC times is measured over the
capture and recorded in :meth:`facts` (``clock_offset_ns``, ``clock_drift_ppm``).
"""

from __future__ import annotations

import threading
import time
import wave
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.drivers.base import AudioBlock
from tactilecli.errors import DriverError

__all__ = ["InputDevice", "SoundDeviceMicrophone", "WavMicrophone", "list_input_devices", "resolve_device"]

SAMPLE_RATE = 44100
BLOCK = 1024


def _sounddevice() -> Any:
    try:
        import sounddevice as sd
    except OSError as exc:  # PortAudio library missing
        raise DriverError(
            f"microphones: PortAudio is not installed ({exc}); install it with `apt-get install libportaudio2`"
        ) from exc
    except ImportError as exc:  # pragma: no cover - sounddevice is a dependency
        raise DriverError(f"microphones: cannot import sounddevice ({exc})") from exc
    return sd


@dataclass(frozen=True)
class InputDevice:
    """One audio input device as PortAudio lists it."""

    index: int
    name: str
    hostapi: str
    max_input_channels: int
    default_samplerate: float
    is_default: bool


def list_input_devices() -> list[InputDevice]:
    """Every device with at least one input channel. Raises DriverError without PortAudio."""
    sd = _sounddevice()
    try:
        devices = sd.query_devices()
        hostapis = sd.query_hostapis()
        default_in = sd.default.device[0]
    except Exception as exc:
        raise DriverError(f"microphones: PortAudio cannot list devices ({exc})") from exc
    out = []
    for i, d in enumerate(devices):
        if int(d["max_input_channels"]) < 1:
            continue
        out.append(
            InputDevice(
                index=i,
                name=str(d["name"]),
                hostapi=str(hostapis[d["hostapi"]]["name"]),
                max_input_channels=int(d["max_input_channels"]),
                default_samplerate=float(d["default_samplerate"]),
                is_default=i == default_in,
            )
        )
    return out


def resolve_device(spec: str | int | None, channels: int) -> InputDevice:
    """The input device for ``--mic``: an index, a name substring, or "default"/None.

    Raises DriverError when no input device exists, none matches, or it has too few channels.
    """
    devices = list_input_devices()
    if not devices:
        raise DriverError(
            "--mic: no audio input device found (PortAudio lists none); connect the contact microphones' "
            "audio interface, or use --mic wav:FILE for a dry run"
        )
    chosen: InputDevice | None
    if spec is None or spec == "default":
        chosen = next((d for d in devices if d.is_default), devices[0])
    elif isinstance(spec, int) or str(spec).isdigit():
        idx = int(spec)
        chosen = next((d for d in devices if d.index == idx), None)
        if chosen is None:
            raise DriverError(
                f"--mic {spec}: no input device with that index (inputs: "
                + ", ".join(f"{d.index} {d.name!r}" for d in devices)
                + ")"
            )
    else:
        matches = [d for d in devices if str(spec).lower() in d.name.lower()]
        if not matches:
            raise DriverError(
                f"--mic {spec!r}: no input device name contains it (inputs: "
                + ", ".join(f"{d.index} {d.name!r}" for d in devices)
                + ")"
            )
        chosen = matches[0]
    if chosen.max_input_channels < channels:
        raise DriverError(
            f"--mic {spec!r}: device {chosen.index} {chosen.name!r} has {chosen.max_input_channels} input channel(s), "
            f"{channels} requested"
        )
    return chosen


class SoundDeviceMicrophone:
    """``channels`` contact microphones on one audio interface, int16 at ``sample_rate``."""

    def __init__(self, device: str | int | None = None, *, channels: int = 2, sample_rate: int = SAMPLE_RATE,
                 block: int = BLOCK) -> None:
        if channels < 1:
            raise DriverError(f"audio channels: {channels} (expected >= 1)")
        self.channels = channels
        self.sample_rate = sample_rate
        self.block = block
        self._spec = device
        self._device: InputDevice | None = None
        self._stream: Any = None
        self._lock = threading.Lock()
        self._pending: list[AudioBlock] = []
        self._frames = 0
        self._first_adc: float | None = None
        self._last_adc: float | None = None
        self._stream_to_host_ns = 0
        self._offset_ns = 0
        self._t0_ns = 0
        self._overflows = 0

    def start(self, clock_ns: int) -> None:
        sd = _sounddevice()
        self._device = resolve_device(self._spec, self.channels)
        self._offset_ns = clock_ns - time.monotonic_ns()
        try:
            self._stream = sd.InputStream(
                device=self._device.index,
                channels=self.channels,
                samplerate=self.sample_rate,
                blocksize=self.block,
                dtype="int16",
                callback=self._callback,
            )
            self._stream_to_host_ns = time.monotonic_ns() - int(self._stream.time * 1e9)
            self._stream.start()
        except Exception as exc:
            raise DriverError(
                f"--mic {self._device.index} {self._device.name!r}: cannot open {self.channels} channel(s) at "
                f"{self.sample_rate} Hz ({exc})"
            ) from exc

    def _callback(self, indata: np.ndarray, frames: int, time_info: Any, status: Any) -> None:
        adc = float(time_info.inputBufferAdcTime) or float(getattr(self._stream, "time", 0.0))
        if status and status.input_overflow:
            self._overflows += 1
        with self._lock:
            if self._first_adc is None:
                self._first_adc = adc
                self._t0_ns = int(adc * 1e9) + self._stream_to_host_ns + self._offset_ns
            self._last_adc = adc
            t_ns = self._t0_ns + round(self._frames * 1e9 / self.sample_rate)
            self._frames += frames
            self._pending.append(AudioBlock(t_ns=t_ns, samples=np.array(indata, dtype=np.int16, copy=True)))

    def read(self, until_ns: int | None = None) -> list[AudioBlock]:
        with self._lock:
            if until_ns is None:
                out, self._pending = self._pending, []
            else:
                k = 0
                while k < len(self._pending) and self._pending[k].t_ns < until_ns:
                    k += 1
                out, self._pending = self._pending[:k], self._pending[k:]
        return out

    def stop(self) -> list[AudioBlock]:
        if self._stream is not None:
            try:
                self._stream.stop()
                self._stream.close()
            except Exception:
                pass
            self._stream = None
        return self.read()

    def drift_ppm(self) -> float:
        """Counted vs. reported sample clock, parts per million (0 until two blocks arrived)."""
        with self._lock:
            if self._first_adc is None or self._last_adc is None or self._frames <= self.block:
                return 0.0
            counted = (self._frames - self.block) / self.sample_rate
            reported = self._last_adc - self._first_adc
        return 0.0 if counted <= 0 else (reported - counted) / counted * 1e6

    def facts(self) -> Mapping[str, str]:
        d = self._device
        return {
            "driver": "sounddevice",
            "device": "" if d is None else f"{d.index} {d.name} ({d.hostapi})",
            "channels": str(self.channels),
            "sample_rate": str(self.sample_rate),
            "clock_offset_ns": str(self._offset_ns + self._stream_to_host_ns),
            "clock_mapping": "robot_ns = portaudio_adc_time_ns + clock_offset_ns (first block), then sample counting",
            "clock_drift_ppm": f"{self.drift_ppm():.1f}",
            "input_overflows": str(self._overflows),
        }


class WavMicrophone:
    """Plays a WAV file (16-bit PCM) through the Microphone protocol, paced by the robot clock.

    ``read(until_ns)`` returns the blocks whose last sample is due by ``until_ns`` (or, with
    None, by ``clock()`` when given, e.g. the robot's ``clock_ns``, else by the host time elapsed
    since ``start``), so never a block starting at or after ``until_ns``. The file loops when
    ``loop`` is set; otherwise it pads with silence once exhausted. ``channels`` other than the
    file's are refused.
    """

    def __init__(self, path: str | Path, *, block: int = BLOCK, loop: bool = True,
                 clock: Callable[[], int] | None = None) -> None:
        self.path = Path(path)
        self.clock = clock
        self.block = block
        self.loop = loop
        if not self.path.is_file():
            raise DriverError(f"--mic wav:{self.path}: no such file (expected a 16-bit PCM WAV)")
        try:
            with wave.open(str(self.path), "rb") as w:
                if w.getsampwidth() != 2 or w.getcomptype() != "NONE":
                    raise DriverError(
                        f"--mic wav:{self.path}: {8 * w.getsampwidth()}-bit {w.getcomptype()} (expected 16-bit PCM)"
                    )
                self.channels = w.getnchannels()
                self.sample_rate = w.getframerate()
                raw = w.readframes(w.getnframes())
        except (wave.Error, EOFError) as exc:
            raise DriverError(f"--mic wav:{self.path}: not a readable WAV file ({exc})") from exc
        self._data = np.frombuffer(raw, dtype="<i2").reshape(-1, self.channels)
        if self._data.shape[0] == 0:
            raise DriverError(f"--mic wav:{self.path}: no samples")
        self._t0_ns = 0
        self._host0_ns = 0
        self._next = 0  # next block index
        self._running = False

    def start(self, clock_ns: int) -> None:
        self._t0_ns = clock_ns
        self._host0_ns = time.monotonic_ns()
        self._next = 0
        self._running = True

    def _block(self, k: int) -> np.ndarray:
        n = self._data.shape[0]
        start = k * self.block
        if self.loop:
            idx = (np.arange(start, start + self.block)) % n
            return self._data[idx]
        out = np.zeros((self.block, self.channels), dtype=np.int16)
        if start < n:
            part = self._data[start : start + self.block]
            out[: part.shape[0]] = part
        return out

    def _stamp(self, k: int) -> int:
        return self._t0_ns + round(k * self.block * 1e9 / self.sample_rate)

    def read(self, until_ns: int | None = None) -> list[AudioBlock]:
        if not self._running:
            return []
        if until_ns is None:
            until_ns = self.clock() if self.clock is not None else self._t0_ns + (time.monotonic_ns() - self._host0_ns)
        out = []
        # a block is ready once its last sample is due
        while self._stamp(self._next + 1) <= until_ns:
            out.append(AudioBlock(t_ns=self._stamp(self._next), samples=self._block(self._next)))
            self._next += 1
        return out

    def stop(self) -> list[AudioBlock]:
        rest = self.read(None)
        self._running = False
        return rest

    def facts(self) -> Mapping[str, str]:
        return {
            "driver": "wav",
            "device": str(self.path),
            "channels": str(self.channels),
            "sample_rate": str(self.sample_rate),
            "clock_offset_ns": "0",
            "clock_mapping": "file sample k at robot clock start + k / sample_rate",
        }
