"""RecordingWriter: files decode with no plugin in rosbags' AnyReader and mcap-ros2-support."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from tactilecli.errors import RecordingError
from tactilecli.recording import COMPRESSIONS, RecordingWriter
from tactilecli.recording.msgdefs import EP_EVENT_MSG
from tactilecli.schemas import load_schema, msg_definition
from tests.recording.conftest import JOINTS, write_trial


def test_ep_event_msg_file_matches_embedded_definition() -> None:
    assert msg_definition("tactilecli_msgs/msg/EpEvent") == EP_EVENT_MSG


@pytest.mark.parametrize("compression", COMPRESSIONS)
def test_mcap_ros2_support_decodes_everything(tmp_path: Path, compression: str) -> None:
    path = tmp_path / "t.mcap"
    truth = write_trial(path, compression=compression, seconds=2.0)
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        header = reader.get_header()
        assert header.profile == "ros2"
        audio, wrench, joints, events = [], [], [], []
        for schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            if channel.topic == "/tactile/audio":
                audio.append(np.frombuffer(bytes(msg.audio.data), dtype="<i2"))
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                assert stamp == message.log_time
            elif channel.topic == "/franka/ee_wrench":
                f, tq = msg.wrench.force, msg.wrench.torque
                wrench.append([f.x, f.y, f.z, tq.x, tq.y, tq.z])
                assert msg.header.frame_id == "base"
            elif channel.topic == "/franka/joint_states":
                joints.append(list(msg.position))
                assert tuple(msg.name) == JOINTS
            elif channel.topic == "/tactile/ep_event":
                events.append((msg.ep, msg.kind, msg.index, json.loads(msg.params_json)))
            elif channel.topic == "/tactile/audio_info":
                assert (msg.channels, msg.sample_rate, msg.sample_format) == (2, 44100, "S16LE")
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert summary.statistics.message_count == len(audio) + 3 * len(wrench) + len(events) + 1
    np.testing.assert_array_equal(np.concatenate(audio).reshape(-1, 2), truth["audio"])
    np.testing.assert_array_equal(np.array(wrench), truth["wrench"])
    np.testing.assert_array_equal(np.array(joints), truth["q"])
    assert events == [("swing", "begin", 0, {"amplitude_deg": 24.1}), ("swing", "end", 0, {})]
    assert meta["tactilecli.object"]["object_id"] == "jar-03"


def test_rosbags_anyreader_decodes_with_definitions_from_the_file(tmp_path: Path) -> None:
    path = tmp_path / "t.mcap"
    truth = write_trial(path, seconds=2.0, channels=1)
    with AnyReader([path]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics["/tactile/ep_event"] == "tactilecli_msgs/msg/EpEvent"
        twist, audio = [], []
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/franka/ee_velocity":
                twist.append(
                    [
                        msg.twist.linear.x,
                        msg.twist.linear.y,
                        msg.twist.linear.z,
                        msg.twist.angular.x,
                        msg.twist.angular.y,
                        msg.twist.angular.z,
                    ]
                )
            elif conn.topic == "/tactile/audio":
                audio.append(msg.audio.data.view("<i2"))
    np.testing.assert_array_equal(np.array(twist), truth["twist"])
    np.testing.assert_array_equal(np.concatenate(audio)[:, None], truth["audio"])


def test_output_is_deterministic(tmp_path: Path) -> None:
    write_trial(tmp_path / "a.mcap", seconds=1.5, seed=3)
    write_trial(tmp_path / "b.mcap", seconds=1.5, seed=3)
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def test_series_methods_write_the_same_bytes_as_per_message_calls(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    t = np.arange(250, dtype=np.int64) * 10_000_000
    f, tq = rng.standard_normal((250, 3)), rng.standard_normal((250, 3))
    audio = (rng.standard_normal((5000, 2)) * 100).astype(np.int16)
    with RecordingWriter(tmp_path / "a.mcap") as w:
        w.write_wrench_series(t, f, tq)
        w.write_twist_series(t, tq, f)
        w.write_audio_stream(0, audio, 44100)
    with RecordingWriter(tmp_path / "b.mcap") as w:
        for i in range(250):
            w.write_wrench(int(t[i]), f[i], tq[i])
        for i in range(250):
            w.write_twist(int(t[i]), tq[i], f[i])
        for k in range(5):
            w.write_audio((k * 1024 * 1_000_000_000 + 22050) // 44100, audio[k * 1024 : (k + 1) * 1024])
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def test_generic_messages_and_images(tmp_path: Path) -> None:
    path = tmp_path / "g.mcap"
    with RecordingWriter(path, compression="lz4") as w:
        w.write_message("/goal", "geometry_msgs/msg/PointStamped", 5_000, {"point": {"x": 1.5, "y": -2.0}})
        w.write_image("/camera/ext/image/compressed", 6_000, b"\xff\xd8fakejpeg\xff\xd9", frame_id="ext_camera")
        w.write_message(
            "/custom",
            "my_msgs/msg/Thing",
            7_000,
            {"value": 3, "names": ["a", "b"]},
            msgdef="int32 value\nstring[] names\n",
        )
    with path.open("rb") as f:
        out = {
            c.topic: m for _s, c, _m, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
        }
    assert out["/goal"].point.x == 1.5 and out["/goal"].header.stamp.nanosec == 5_000
    assert bytes(out["/camera/ext/image/compressed"].data) == b"\xff\xd8fakejpeg\xff\xd9"
    assert out["/custom"].value == 3 and list(out["/custom"].names) == ["a", "b"]


def test_exit_on_exception_still_finalises(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    with pytest.raises(KeyboardInterrupt), RecordingWriter(path) as w:
        w.write_wrench(0, (1, 2, 3), (4, 5, 6))
        raise KeyboardInterrupt
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count == 1


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_a_chunk_write_waits_for_the_chunk(tmp_path: Path, signum: int,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """A Ctrl-C (or SIGTERM) that arrives while a chunk, its message indexes and its chunk index
    are being written is delivered once they are all on disk, so the finalised file needs no
    recovery and holds every message written before it."""
    path = tmp_path / "sig.mcap"

    class Stop(BaseException):
        pass

    def stop(sig: int, frame: object) -> None:
        raise Stop

    previous = signal.signal(signal.SIGTERM, stop)
    previous_int = signal.signal(signal.SIGINT, stop)
    try:
        w = RecordingWriter(path, chunk_seconds=0.5)
        emit = w._emit
        calls = {"n": 0, "in_chunk": False}

        def emit_then_signal(data: bytes) -> None:
            emit(data)
            calls["n"] += 1
            if data[:1] == b"\x06" and not calls["in_chunk"]:  # the first Chunk record (opcode 6)
                calls["in_chunk"] = True
                signal.raise_signal(signum)

        monkeypatch.setattr(w, "_emit", emit_then_signal)
        written = 0
        with pytest.raises(Stop):
            for k in range(400):  # 4 s at 100 Hz: the first chunk closes at 0.5 s
                w.write_wrench(1_000_000_000 + k * 10_000_000, (k, 0, 0), (0, 0, 0))
                written += 1
        assert calls["in_chunk"]
        w.close()
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == written
        xs = [m.wrench.force.x for _s, _c, _m, m in reader.iter_decoded_messages(log_time_order=True)]
    assert xs == list(range(written))  # each message once, none lost or repeated
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    with path.open("rb") as f:  # every chunk once in the data section, each indexed
        chunks = sum(isinstance(r, Chunk) for r in StreamReader(f, emit_chunks=True, validate_crcs=True).records)
    assert chunks == len(summary.chunk_indexes)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda w: w.write_audio(0, np.zeros((4, 2), dtype=np.float32)), "dtype float32: expected int16"),
        (lambda w: w.write_wrench(-1, (0, 0, 0), (0, 0, 0)), "timestamp -1 ns"),
        (lambda w: w.write_wrench(0, (0, 0), (0, 0, 0)), "expected two 3-vectors"),
        (lambda w: w.write_joint_state(0, ["a", "b"], [1.0]), "position has 1 values, expected 2"),
        (lambda w: w.write_ep_event(0, "swing", "middle", 0), "kind 'middle'"),
        (lambda w: w.write_ep_event(0, "swing", "begin", 0, {"x": float("nan")}), "JSON-serialisable"),
        (lambda w: w.add_metadata("tactilecli.object", {"seed": 3}), "key 'seed': expected str -> str"),
        (lambda w: w.write_message("/x", "nope_msgs/msg/X", 0, {}), "unknown; pass msgdef="),
        (lambda w: w.write_message("/x", "geometry_msgs/msg/Point", 0, {"w": 1.0}), "w: not a field"),
        (lambda w: w.write_audio_info(sample_rate=0, channels=1), "sample_rate 0"),
        (
            lambda w: (
                w.write_wrench(0, (0, 0, 0), (0, 0, 0)),
                w.write_message("/franka/ee_wrench", "geometry_msgs/msg/Point", 0, {}),
            ),
            "already has type",
        ),
    ],
)
def test_bad_calls_raise_recording_error(tmp_path: Path, call, match: str) -> None:  # noqa: ANN001
    with RecordingWriter(tmp_path / "e.mcap") as w, pytest.raises(RecordingError, match=match):
        call(w)


def test_bad_options(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="compression 'gzip'"):
        RecordingWriter(tmp_path / "a.mcap", compression="gzip")
    with pytest.raises(RecordingError, match="chunk_seconds 0"):
        RecordingWriter(tmp_path / "a.mcap", chunk_seconds=0)
    with pytest.raises(RecordingError, match="cannot create recording"):
        RecordingWriter(tmp_path / "missing" / "a.mcap")
    w = RecordingWriter(tmp_path / "a.mcap")
    w.close()
    with pytest.raises(RecordingError, match="already closed"):
        w.write_wrench(0, (0, 0, 0), (0, 0, 0))


def test_metadata_schema_file_and_validation(tmp_path: Path) -> None:
    from tactilecli.recording.metadata import METADATA_SCHEMA

    assert load_schema("recording-metadata") == METADATA_SCHEMA
    with RecordingWriter(tmp_path / "m.mcap") as w:
        w.add_metadata("tactilecli.object", {"object_id": "cup-1", "content": "granular", "geometry": '{"r": 0.04}'})
        w.add_metadata("my_lab.notes", {"operator": "ada"})
        with pytest.raises(RecordingError, match=r"metadata 'tactilecli.object' key 'content': 'sand' is not one of"):
            w.add_metadata("tactilecli.object", {"object_id": "cup-1", "content": "sand"})
        with pytest.raises(RecordingError, match=r"key '<record>': 'trial_id' is a required property"):
            w.add_metadata("tactilecli.trial", {"seed": "3"})
        with pytest.raises(RecordingError, match=r"key 'ep_schedule': expected a JSON string"):
            w.add_metadata("tactilecli.trial", {"trial_id": "t", "ep_schedule": "[swing"})


T0 = 1_700_000_000_000_000_000  # a robot clock in ns since 1970, as the drivers stamp


def _log_times(path: Path) -> tuple[int, int, dict[str, list[int]]]:
    with path.open("rb") as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics
        times: dict[str, list[int]] = {}
        for _schema, channel, msg in reader.iter_messages(log_time_order=False):
            times.setdefault(channel.topic, []).append(msg.log_time)
    return stats.message_start_time, stats.message_end_time, times


def test_audio_info_without_t_ns_is_logged_at_the_first_stamp(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    with RecordingWriter(path) as w:
        w.write_audio_info(sample_rate=44100, channels=1)  # no t_ns: held back until a stamp arrives
        w.write_wrench(T0 + 5, (0, 0, 0), (0, 0, 0))
        w.write_audio(T0 + 7, np.zeros((8, 1), np.int16))
        assert w.last_stamp_ns == T0 + 7
    start, end, times = _log_times(path)
    assert start == T0 + 5 and end == T0 + 7
    assert times["/tactile/audio_info"] == [T0 + 5]
    assert min(t for ts in times.values() for t in ts) == T0 + 5


def test_audio_info_alone_is_still_written(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    with RecordingWriter(path) as w:
        w.write_audio_info(sample_rate=44100, channels=2)
        assert w.last_stamp_ns is None
    assert _log_times(path)[2] == {"/tactile/audio_info": [0]}


def test_a_zero_based_recording_may_log_at_zero(tmp_path: Path) -> None:
    path = tmp_path / "z.mcap"
    with RecordingWriter(path) as w:  # a demo's step clock starts at 0 ns
        w.write_audio_info(sample_rate=44100, channels=1)
        w.write_joint_state(0, ["a"], [0.0])
        w.write_message("/task/strategy", "std_msgs/msg/String", 0, {"data": "{}"})
        w.write_joint_state(66_666_667, ["a"], [0.1])
    start, end, times = _log_times(path)
    assert (start, end) == (0, 66_666_667) and times["/tactile/audio_info"] == [0]


@pytest.mark.parametrize(
    ("calls", "match"),
    [
        # AudioInfo logged at 0 (the old session bug), then the sensors on the robot clock
        (lambda w: (w.write_audio_info(44100, 1, t_ns=0), w.write_wrench(T0, (0, 0, 0), (0, 0, 0))),
         r"/tactile/audio_info: logged at 0 ns, but the recording's first stamp is 1700000000000000000 ns"),
        (lambda w: (w.write_wrench(T0, (0, 0, 0), (0, 0, 0)), w.write_audio_info(44100, 1, t_ns=0)),
         r"/tactile/audio_info: log time 0 ns in a recording stamped from 1700000000000000000 ns"),
        (lambda w: (w.write_wrench(T0, (0, 0, 0), (0, 0, 0)), w.write_ep_event(0, "swing", "begin", 0)),
         r"/tactile/ep_event: log time 0 ns in a recording stamped from"),
        (lambda w: (w.write_audio(T0, np.zeros((4, 1), np.int16)), w.write_joint_state(0, ["a"], [0.0])),
         r"/franka/joint_states: log time 0 ns"),
        (lambda w: (w.write_twist(T0, (0, 0, 0), (0, 0, 0)),
                    w.write_wrench_series(np.array([T0 + 1, 0]), np.zeros((2, 3)), np.zeros((2, 3)))),
         r"/franka/ee_wrench: log time 0 ns"),
        (lambda w: (w.write_wrench(T0, (0, 0, 0), (0, 0, 0)),
                    w.write_message("/task/strategy", "std_msgs/msg/String", 0, {"data": "x"})),
         r"/task/strategy: log time 0 ns"),
        (lambda w: (w.write_wrench(T0, (0, 0, 0), (0, 0, 0)), w.write_image("/cam", 0, b"\xff\xd8")),
         r"/cam: log time 0 ns"),
    ],
)
def test_log_time_zero_is_refused_on_a_stamped_recording(tmp_path: Path, calls, match: str) -> None:  # noqa: ANN001
    with RecordingWriter(tmp_path / "r.mcap") as w, pytest.raises(RecordingError, match=match):
        calls(w)


def test_trial_end_record_is_validated(tmp_path: Path) -> None:
    with RecordingWriter(tmp_path / "e.mcap") as w:
        w.add_metadata("tactilecli.trial_end", {"status": "interrupted", "last_stamp_ns": str(T0)})
        with pytest.raises(RecordingError, match=r"key 'status': 'stopped' is not one of"):
            w.add_metadata("tactilecli.trial_end", {"status": "stopped", "last_stamp_ns": "0"})
        with pytest.raises(RecordingError, match=r"'last_stamp_ns' is a required property"):
            w.add_metadata("tactilecli.trial_end", {"status": "complete"})
