"""The committed fixtures (fixtures/recordings, regenerate with make_fixtures.py) read as expected."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from tactilecli.recording import inspect_recording, read_recording
from tactilecli.recording.kinematics import ee_velocity

FIX = Path(__file__).resolve().parents[2] / "fixtures" / "recordings"
EXPECTED = json.loads((FIX / "expected.json").read_text())

CASES = [
    ("tactilecli_trial.mcap", None, "tactilecli_trial.mcap"),
    ("ros1_trial.bag", None, "short"),
    ("rosbag2_sqlite3", None, "short"),
    ("rosbag2_mcap", None, "short"),
    ("franka_ros2.mcap", "franka_ros2", "short"),
    ("franka_ros.bag", "franka_ros", "short"),
]


@pytest.mark.parametrize(("name", "topic_map", "key"), CASES)
def test_fixture_reads_to_the_expected_streams(name: str, topic_map: str | None, key: str) -> None:
    exp = EXPECTED[key]
    rec = read_recording(FIX / name, topic_map)
    assert rec.warnings == ()
    a = rec.audio
    assert a is not None and (a.sample_rate, a.channels) == (exp["sample_rate"], exp["channels"])
    assert a.n_chunks == exp["audio_chunks"] and a.samples.shape[0] == exp["audio_samples"]
    assert int(a.samples.astype(np.int64).sum()) == exp["audio_sum"]
    assert int(a.stamps_ns[0]) == exp["audio_first_stamp_ns"]
    w = rec.wrench
    assert w is not None and w.values.shape == (exp["n_100hz"], 6)
    np.testing.assert_allclose(w.values[[0, -1]], exp["wrench"], rtol=0, atol=1e-12)
    assert int(w.stamps_ns[0]) == exp["t0_ns"] and int(w.stamps_ns[-1]) == exp["t_last_ns"]
    assert rec.start_ns == exp["t0_ns"]
    assert [[e.ep, e.kind, e.index, e.params] for e in rec.events] == exp["events"]
    assert [e.t_ns for e in rec.events] == exp["event_t_ns"]
    assert rec.joints is not None
    np.testing.assert_allclose(rec.joints.position[[0, -1], :7], exp["q"], atol=1e-12)
    v = rec.velocity
    assert v is not None and v.columns == ("vx", "vy", "vz")
    if topic_map is None:
        np.testing.assert_allclose(v.values[[0, -1]], exp["twist_linear"], atol=1e-12)
    else:  # franka maps: end-effector velocity from measured joints through Panda kinematics
        q, dq = np.array(exp["q"]), np.array(exp["dq"])
        np.testing.assert_allclose(v.values[[0, -1]], ee_velocity(q, dq)[:, :3], atol=1e-9)
    if name.endswith(".mcap"):
        assert rec.metadata["tactilecli.object"] == exp["object"]


@pytest.mark.parametrize(("name", "topic_map", "key"), CASES)
def test_fixture_inspects(name: str, topic_map: str | None, key: str) -> None:
    info = inspect_recording(FIX / name)
    exp = EXPECTED[key]
    by_topic = {t["topic"]: t for t in info["topics"]}
    assert by_topic["/tactile/audio"]["count"] == exp["audio_chunks"]
    assert info["complete"] is True
    assert abs(info["duration_s"] - (exp["t_last_ns"] - exp["t0_ns"]) / 1e9) < 0.05
    for t in info["topics"]:
        if t["count"] > 10:
            assert t["gaps"] == 0 and t["rate_hz"] > 40


def test_franka_ros2_fixture_decodes_in_anyreader_without_ros() -> None:
    with AnyReader([FIX / "franka_ros2.mcap"]) as reader:
        conn = next(c for c in reader.connections if c.msgtype == "franka_msgs/msg/FrankaRobotState")
        _c, _t, raw = next(iter(reader.messages(connections=[conn])))
        msg = reader.deserialize(raw, conn.msgtype)
    np.testing.assert_allclose(
        [msg.o_f_ext_hat_k.wrench.force.y, msg.measured_joint_state.position[1]],
        [EXPECTED["short"]["wrench"][0][1], EXPECTED["short"]["q"][0][1]],
    )


def test_franka_ros2_twist_field_instead_of_kinematics(tmp_path: Path) -> None:
    m = tmp_path / "m.yaml"
    m.write_text(
        "base: franka_ros2\nvelocity: {topic: /franka_robot_state_broadcaster/robot_state, field: o_dp_ee_d}\n"
    )
    rec = read_recording(FIX / "franka_ros2.mcap", m)
    assert rec.velocity is not None and rec.velocity.values.shape == (EXPECTED["short"]["n_100hz"], 3)
    assert (rec.velocity.values == 0).all()  # the fixture leaves the desired twist at zero
    assert rec.wrench is not None and rec.wrench.values.shape == (EXPECTED["short"]["n_100hz"], 6)
