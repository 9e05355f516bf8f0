"""Microphones: WAV playback through the protocol, device resolution, clock mapping, `devices`."""

from __future__ import annotations

import json
import os
import types
import wave

import numpy as np
import pytest
from typer.testing import CliRunner

from tactilecli.drivers import audio_devices
from tactilecli.drivers.audio_devices import SoundDeviceMicrophone, WavMicrophone, list_input_devices, resolve_device
from tactilecli.drivers.franky import make_franky_driver, make_microphone
from tactilecli.errors import ConfigError, DriverError


def _wav(path, samples: np.ndarray, rate: int = 44100, width: int = 2) -> None:
    with wave.open(str(path), "wb") as w:
        w.setnchannels(samples.shape[1])
        w.setsampwidth(width)
        w.setframerate(rate)
        w.writeframes(samples.astype("<i2").tobytes() if width == 2 else samples.astype(np.uint8).tobytes())


def test_wav_microphone_blocks_are_stamped_on_the_robot_clock(tmp_path) -> None:
    rng = np.random.default_rng(0)
    data = rng.integers(-30000, 30000, size=(5000, 2)).astype(np.int16)
    _wav(tmp_path / "a.wav", data)
    mic = WavMicrophone(tmp_path / "a.wav", loop=False)
    assert (mic.channels, mic.sample_rate) == (2, 44100)
    t0 = 1_000_000_000_000
    mic.start(t0)
    blocks = mic.read(t0 + int(3 * 1024 / 44100 * 1e9) + 1)
    assert [b.t_ns for b in blocks] == [t0 + round(k * 1024 * 1e9 / 44100) for k in range(3)]
    got = np.concatenate([b.samples for b in blocks])
    np.testing.assert_array_equal(got, data[: 3 * 1024])
    # until: never a block starting at or after it; the rest comes later, then silence
    more = mic.read(t0 + int(6 * 1024 / 44100 * 1e9) + 1)
    assert len(more) == 3 and all(b.t_ns < t0 + int(6 * 1024 / 44100 * 1e9) + 1 for b in more)
    tail = np.concatenate([b.samples for b in more])
    np.testing.assert_array_equal(tail[: 5000 - 3072], data[3072:])
    assert not tail[5000 - 3072 :].any()
    assert mic.facts()["driver"] == "wav"


def test_wav_microphone_loops(tmp_path) -> None:
    data = np.arange(1500, dtype=np.int16).reshape(-1, 1)
    _wav(tmp_path / "m.wav", data, rate=8000)
    mic = WavMicrophone(tmp_path / "m.wav")
    mic.start(0)
    blocks = mic.read(int(2 * 1024 / 8000 * 1e9))
    joined = np.concatenate([b.samples[:, 0] for b in blocks])
    np.testing.assert_array_equal(joined, np.arange(2048) % 1500)


@pytest.mark.parametrize("case", ["missing", "8bit", "garbage", "empty"])
def test_wav_microphone_errors(tmp_path, case: str) -> None:
    p = tmp_path / f"{case}.wav"
    if case == "8bit":
        _wav(p, np.zeros((100, 1)), width=1)
        match = r"8-bit NONE \(expected 16-bit PCM\)"
    elif case == "garbage":
        p.write_bytes(b"RIFF0000WAVEnope")
        match = r"not a readable WAV file"
    elif case == "empty":
        _wav(p, np.zeros((0, 1)))
        match = r"no samples"
    else:
        match = r"no such file"
    with pytest.raises(DriverError, match=match):
        WavMicrophone(p)


@pytest.fixture
def portaudio() -> None:
    """PortAudio (Debian's libportaudio2) loaded: skip with the reason here, fail under CI=true."""
    from tests.conftest import require_system

    try:
        audio_devices._sounddevice()
    except DriverError as exc:
        require_system("PortAudio", False, f"{exc}")


def test_no_input_device_is_a_clear_error(portaudio: None) -> None:
    devices = list_input_devices()
    if devices:
        assert resolve_device(devices[0].index, 1).index == devices[0].index
        with pytest.raises(DriverError, match=r"no input device with that index"):
            resolve_device(9999, 1)
        with pytest.raises(DriverError, match=r"no input device name contains it"):
            resolve_device("no-such-microphone-xyz", 1)
    else:
        with pytest.raises(DriverError, match=r"--mic: no audio input device found"):
            resolve_device("default", 2)
        with pytest.raises(DriverError, match=r"no audio input device found"):
            SoundDeviceMicrophone("default").start(0)


def test_sounddevice_clock_mapping_counts_samples() -> None:
    """The PortAudio callback path: ADC times map onto the robot clock; stamps count samples."""
    mic = SoundDeviceMicrophone("default", channels=2, sample_rate=44100, block=1024)
    mic._offset_ns = 5_000_000_000  # robot clock - host clock
    mic._stream_to_host_ns = 2_000_000_000  # host clock - stream clock
    status = types.SimpleNamespace(input_overflow=False)
    adc0 = 10.0
    for k in range(4):
        # reported ADC times drift +100 ppm against the sample count
        info = types.SimpleNamespace(inputBufferAdcTime=adc0 + k * 1024 / 44100 * (1 + 1e-4))
        mic._callback(np.full((1024, 2), k, dtype=np.int16), 1024, info, status)
    first = int(adc0 * 1e9) + 2_000_000_000 + 5_000_000_000
    blocks = mic.read(first + round(2 * 1024 * 1e9 / 44100))
    assert [b.t_ns for b in blocks] == [first, first + round(1024 * 1e9 / 44100)]
    assert mic.read()[0].samples[0, 0] == 2
    assert mic.drift_ppm() == pytest.approx(100.0, abs=0.5)
    assert mic.facts()["clock_offset_ns"] == str(7_000_000_000)


def test_make_microphone_choices(tmp_path) -> None:
    _wav(tmp_path / "x.wav", np.zeros((2048, 2), dtype=np.int16))
    assert isinstance(make_microphone(f"wav:{tmp_path / 'x.wav'}"), WavMicrophone)
    assert isinstance(make_microphone("3", {"channels": 4}), SoundDeviceMicrophone)
    with pytest.raises(ConfigError, match=r"audio.channels: 0"):
        make_microphone("default", {"channels": 0})
    with pytest.raises(ConfigError, match=r"audio.gain: unknown key"):
        make_microphone("default", {"gain": 2})
    robot, mic = make_franky_driver("172.16.0.2", f"wav:{tmp_path / 'x.wav'}", {"audio": {"loop": False}})
    assert robot.name == "franky" and mic.channels == 2


def test_devices_command_json_and_text(portaudio: None) -> None:
    from tactilecli.cli.main import app

    runner = CliRunner()
    res = runner.invoke(app, ["devices", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["kind"] == "devices" and isinstance(doc["inputs"], list)
    assert len(doc["inputs"]) == len(list_input_devices())
    res = runner.invoke(app, ["devices"])
    assert res.exit_code == 0


def test_devices_command_reports_missing_portaudio(monkeypatch) -> None:
    """Without PortAudio the command exits 1 with one line naming the package to install."""
    from tactilecli.cli.main import app

    def broken() -> None:
        raise DriverError("microphones: PortAudio is not installed (libportaudio.so: cannot open); install it with `apt-get install libportaudio2`")

    monkeypatch.setattr(audio_devices, "_sounddevice", broken)
    res = CliRunner().invoke(app, ["devices"])
    assert res.exit_code == 1
    assert "apt-get install libportaudio2" in res.output


def test_portaudio_present_in_ci() -> None:
    try:
        audio_devices._sounddevice()
    except DriverError as exc:
        if os.environ.get("CI") == "true":
            raise
        pytest.skip(f"PortAudio missing here: {exc}")
