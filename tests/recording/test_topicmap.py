"""Topic maps: built-ins, user YAML/TOML files validated with the bad key named."""

from __future__ import annotations

from pathlib import Path

import pytest

from tactilecli.errors import TopicMapError
from tactilecli.recording import BUILTIN_MAPS, TopicMap, load_topic_map, read_recording
from tactilecli.recording.topicmap import TOPIC_MAP_SCHEMA
from tactilecli.schemas import load_schema
from tests.recording.conftest import write_trial


def test_schema_file_matches_embedded_schema() -> None:
    assert load_schema("topic-map") == TOPIC_MAP_SCHEMA


def test_builtins() -> None:
    assert load_topic_map(None) is BUILTIN_MAPS["tactilecli"]
    fr2 = load_topic_map("franka_ros2")
    assert fr2.wrench is not None and fr2.wrench.field == "o_f_ext_hat_k" and fr2.velocity_from_joints
    fr1 = load_topic_map("franka_ros")
    assert fr1.joints is not None and (fr1.joints.position, fr1.joints.velocity) == ("q", "dq")
    tm = TopicMap(name="x")
    assert load_topic_map(tm) is tm


def test_yaml_and_toml_maps(tmp_path: Path) -> None:
    y = tmp_path / "m.yaml"
    y.write_text(
        "name: lab\nbase: franka_ros2\naudio: {topic: /mic/audio}\n"
        "velocity: {topic: /franka_robot_state_broadcaster/robot_state, field: o_dp_ee_d}\n"
    )
    tm = load_topic_map(y)
    assert tm.name == "lab" and tm.audio is not None and tm.audio.topic == "/mic/audio"
    assert not tm.velocity_from_joints and tm.velocity is not None and tm.velocity.field == "o_dp_ee_d"
    assert tm.wrench is not None and tm.wrench.field == "o_f_ext_hat_k"  # from the base
    t = tmp_path / "m.toml"
    t.write_text('[wrench]\ntopic = "/ft/wrench"\n[ep_event]\ntopic = "/ep"\nrequired = false\n')
    tm = load_topic_map(t)
    assert tm.wrench is not None and tm.wrench.topic == "/ft/wrench" and tm.wrench.field == ""
    assert tm.ep_event is not None and tm.ep_event.required is False


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "wrench: {topic: /ft, feild: wrench}\n",
            r"unknown key 'wrench.feild' \(expected one of: field, required, topic\)",
        ),
        ("wrenh: {topic: /ft}\n", r"unknown key 'wrenh'"),
        ("wrench: {topic: ft}\n", r"key 'wrench.topic': 'ft' does not match"),
        ("audio_info: {sample_rate: -3, channels: 1}\n", r"key 'audio_info.sample_rate': -3 is less than the minimum"),
        ("audio_info: {sample_rate: 48000}\n", r"give a 'topic', or both 'sample_rate' and 'channels'"),
        ("velocity: {required: true}\n", r"key 'velocity': expected a 'topic' or 'from: joints'"),
        ("base: ros3\n", r"key 'base'"),
        ("- just\n- a list\n", r"expected a mapping"),
        ("wrench: [unclosed\n", r"does not parse"),
    ],
)
def test_bad_user_maps_name_the_key(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(TopicMapError, match=match):
        load_topic_map(p)


def test_unknown_map_name_and_suffix(tmp_path: Path) -> None:
    with pytest.raises(TopicMapError, match=r"not a built-in map \(tactilecli, franka_ros2, franka_ros\)"):
        load_topic_map("franka_ros3")
    p = tmp_path / "m.ini"
    p.write_text("x")
    with pytest.raises(TopicMapError, match=r"suffix '.ini'"):
        load_topic_map(p)


def test_field_path_that_does_not_exist(tmp_path: Path) -> None:
    path = tmp_path / "t.mcap"
    write_trial(path, seconds=1.2)
    m = tmp_path / "m.yaml"
    m.write_text("wrench: {topic: /franka/ee_wrench, field: wrench.forse}\n")
    with pytest.raises(TopicMapError, match=r"no field 'forse' \(path 'wrench.forse'; fields there: force, torque\)"):
        read_recording(path, m)


def test_map_remaps_topics_and_fields(tmp_path: Path) -> None:
    """Wrench read from the twist topic via a field path: the generic path follows the map."""
    path = tmp_path / "t.mcap"
    truth = write_trial(path, seconds=1.2)
    m = tmp_path / "m.yaml"
    m.write_text("wrench: {topic: /franka/ee_velocity, field: twist}\n")
    with pytest.raises(TopicMapError, match="expected a wrench"):
        read_recording(path, m)
    m.write_text("velocity: {topic: /franka/ee_wrench, field: wrench.force}\n")
    with pytest.raises(TopicMapError, match="expected a twist"):
        read_recording(path, m)
    m.write_text("joints: {topic: /franka/joint_states, required: true}\nvelocity: {from: joints}\n")
    rec = read_recording(path, m)
    assert rec.velocity is not None and rec.velocity.values.shape == (truth["t"].shape[0], 3)
