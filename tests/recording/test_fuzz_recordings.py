"""Fuzz: damaged recordings end in a TactileError or a recovery, never another exception or a hang.

Thousands of randomly truncated, byte-flipped, spliced and shuffled versions of small recordings
(every chunk compression, an unchunked-style uncompressed file, a ROS 1 bag) go through
read_recording (a permissive topic map, so every surviving stream is decoded) and
inspect_recording: 4 x 600 examples.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tactilecli.errors import TactileError
from tactilecli.recording import RecordingWriter, StreamSource, TopicMap, inspect_recording, read_recording
from tests.recording.conftest import JOINTS

FIX = Path(__file__).resolve().parents[2] / "fixtures" / "recordings"

PERMISSIVE = TopicMap(
    name="permissive",
    audio=StreamSource("/tactile/audio", required=False),
    audio_info=StreamSource("/tactile/audio_info", required=False),
    sample_rate=44100,
    channels=1,
    wrench=StreamSource("/franka/ee_wrench", required=False),
    velocity=StreamSource("/franka/ee_velocity", required=False),
    joints=StreamSource("/franka/joint_states", required=False),
    ep_event=StreamSource("/tactile/ep_event", required=False),
)


def _small(compression: str) -> bytes:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "s.mcap"
        rng = np.random.default_rng(0)
        with RecordingWriter(p, compression=compression, chunk_seconds=0.05) as w:
            w.add_metadata("tactilecli.object", {"object_id": "o1", "content": "empty"})
            w.write_audio_info(sample_rate=44100, channels=1)
            for k in range(12):
                t = k * 10_000_000
                w.write_audio(t, (rng.standard_normal((64, 1)) * 100).astype(np.int16))
                w.write_wrench(t, rng.standard_normal(3), rng.standard_normal(3))
                w.write_twist(t, rng.standard_normal(3), rng.standard_normal(3))
                w.write_joint_state(t, JOINTS, rng.standard_normal(8), rng.standard_normal(8), ())
            w.write_ep_event(20_000_000, "tap_table", "begin", 0, {"force_n": 3.0})
            w.write_message("/misc", "geometry_msgs/msg/PointStamped", 30_000_000, {"point": {"x": 1.0}})
        return p.read_bytes()


BASES = {c: _small(c) for c in ("zstd", "lz4", "none")}
BASES["bag"] = (FIX / "ros1_trial.bag").read_bytes()[:20_000]  # a cut ROS 1 bag is a base too
NAMES = sorted(BASES)
_DIR = Path(tempfile.mkdtemp(prefix="tactilecli-fuzz-"))


def _check(data: bytes, suffix: str) -> None:
    path = _DIR / f"f{os.getpid()}{suffix}"
    path.write_bytes(data)
    # The permissive map decodes whatever streams survive; strict-map errors are tested elsewhere.
    for call in (lambda: read_recording(path, PERMISSIVE), lambda: inspect_recording(path)):
        try:
            call()
        except TactileError:
            pass


def _suffix(name: str) -> str:
    return ".bag" if name == "bag" else ".mcap"


# No per-example deadline (the suite's profile, tests/conftest.py): a deadline is a timed
# assertion, and one example of a loaded CI machine took 7.5 s against 5.
FUZZ = settings(
    max_examples=600,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    derandomize=True,
    database=None,
)


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(NAMES), st.data())
def test_truncated(name: str, data: st.DataObject) -> None:
    base = BASES[name]
    cut = data.draw(st.integers(0, len(base)))
    _check(base[:cut], _suffix(name))


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(NAMES), st.lists(st.tuples(st.integers(0, 10**9), st.integers(1, 255)), min_size=1, max_size=6))
def test_byte_flips(name: str, flips: list[tuple[int, int]]) -> None:
    buf = bytearray(BASES[name])
    for pos, x in flips:
        buf[pos % len(buf)] ^= x
    _check(bytes(buf), _suffix(name))


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(NAMES), st.sampled_from(NAMES), st.integers(0, 10**9), st.integers(0, 10**9))
def test_spliced(a: str, b: str, i: int, j: int) -> None:
    x, y = BASES[a], BASES[b]
    _check(x[: i % (len(x) + 1)] + y[j % (len(y) + 1) :], _suffix(a))


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(NAMES), st.integers(0, 10**9), st.integers(1, 400), st.binary(max_size=64))
def test_deleted_and_inserted_runs(name: str, at: int, n: int, junk: bytes) -> None:
    x = BASES[name]
    at %= len(x)
    _check(x[:at] + junk + x[at + n :], _suffix(name))


@pytest.mark.parametrize("name", NAMES)
def test_undamaged_bases_read(name: str) -> None:
    path = _DIR / f"ok{_suffix(name)}"
    path.write_bytes(BASES[name])
    if name == "bag":  # a cut ROS 1 bag has lost its index: rosbags cannot open it, a clear error
        with pytest.raises(TactileError, match=r"ok\.bag: cannot open with rosbags"):
            read_recording(path, PERMISSIVE)
        return
    rec = read_recording(path)
    assert rec.wrench is not None and rec.wrench.values.shape == (12, 6)
