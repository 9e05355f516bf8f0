"""ingest-demos reads demonstration files through the recording reader (read_recording for the
audio, metadata and frames; iter_messages for joints, commands and targets): a hand-written
demonstration round-trips, and a file that breaks the format fails with one clear error."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from tactilecli.dataset.demos import ingest_demos, open_demos
from tactilecli.errors import DatasetError, RecordingError
from tactilecli.recording import TOPICS, RecordingWriter, iter_messages

JOINTS = tuple(f"fr3_joint{i}" for i in range(1, 8)) + ("fr3_finger_joint1",)
N = 4  # steps
DT = 66_666_667  # 15 Hz
SIZE = (8, 12)


def _jpeg(value: int) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.full((*SIZE, 3), value, np.uint8)).save(buf, format="JPEG", quality=95)
    return buf.getvalue()


def write_demo(path: Path, *, n_mics: int = 2, audio_channels: int | None = None, audio_info: bool = True,
               commands: int = N, rate: int = 16000) -> dict[str, np.ndarray]:
    """A demonstration file of N steps, one segment; returns what ingest should read back."""
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (N, 8))
    a = rng.uniform(-1, 1, (N, 8))
    xyz = rng.uniform(0, 1, (N, 3))
    channels = n_mics if audio_channels is None else audio_channels
    with RecordingWriter(path) as w:
        if audio_info:
            w.write_audio_info(rate, channels)
        for k in range(N):
            t = (k + 1) * DT
            w.write_joint_state(t, JOINTS, q[k])
            if k < commands:
                w.write_message(TOPICS["demo_commands"][0], TOPICS["demo_commands"][1], t,
                                {"name": list(JOINTS), "position": [float(v) for v in a[k]]})
            w.write_image(TOPICS["demo_ext"][0], t, _jpeg(40 * k), frame_id="ext")
            w.write_image(TOPICS["demo_wrist"][0], t, _jpeg(200 - 40 * k), frame_id="wrist")
            w.write_message(TOPICS["demo_target"][0], TOPICS["demo_target"][1], t,
                            {"point": {"x": float(xyz[k, 0]), "y": float(xyz[k, 1]), "z": float(xyz[k, 2])}})
            block = rng.integers(-3000, 3000, (rate // 15, channels)).astype(np.int16)
            w.write_audio(t, block)
        facts = {"content": "liquid", "fill": "full", "material": "glass", "rigidity": "rigid"}
        w.add_metadata("tactilecli.demo", {
            "format_version": "1", "task": "pour", "objects": "seen", "episode": "0", "seed": "0", "rate_hz": "15",
            "image_size": json.dumps(list(SIZE)), "n_mics": str(n_mics), "n_steps": str(N),
            "objects_json": json.dumps([{"index": 0, "object_id": "jar-01", "facts": facts}]),
            "segments_json": json.dumps([{"index": 0, "object_index": 0, "strategy": "side_pour_recycle",
                                          "first_step": 0, "n_steps": N}]),
            "result_json": json.dumps({"per_object": [{"success": True}]}),
        })
    return {"qpos": q, "action": a, "target": xyz}


def test_demo_round_trip(tmp_path: Path) -> None:
    want = write_demo(tmp_path / "d.mcap")
    manifest = ingest_demos([tmp_path / "d.mcap"], tmp_path / "set")
    assert manifest["n_steps"] == N and manifest["image_size"] == list(SIZE) and manifest["n_mics"] == 2
    d = open_demos(tmp_path / "set")
    gripper = np.r_[np.ones(7), 2.0]  # the finger joint is half the gripper width
    np.testing.assert_array_equal(d["qpos"], (want["qpos"] * gripper).astype(np.float32))
    np.testing.assert_array_equal(d["action"], (want["action"] * gripper).astype(np.float32))
    np.testing.assert_array_equal(d["target"], want["target"].astype(np.float32))
    assert d["ext"].shape == (N, *SIZE, 3) and abs(int(d["ext"][3].mean()) - 120) <= 2
    assert abs(int(d["wrist"][0].mean()) - 200) <= 2
    assert d["mel"].shape == (N, 2, 64, 139) and np.isfinite(d["mel"]).all()
    assert d["segments"]["object_id"].tolist() == ["jar-01"]


def test_iter_messages_topics_in_order(tmp_path: Path) -> None:
    write_demo(tmp_path / "d.mcap")
    got = list(iter_messages(tmp_path / "d.mcap", [TOPICS["demo_target"][0], "/not/there", TOPICS["joints"][0]]))
    assert [t for t, _s, _m in got] == [TOPICS["demo_target"][0]] * N + [TOPICS["joints"][0]] * N
    assert [s for _t, s, _m in got[:N]] == [(k + 1) * DT for k in range(N)]
    assert list(got[N][2].name) == list(JOINTS)
    with pytest.raises(RecordingError, match="not an MCAP file"):
        (tmp_path / "x.mcap").write_bytes(b"garbage garbage")
        list(iter_messages(tmp_path / "x.mcap", [TOPICS["joints"][0]]))


def test_demo_errors(tmp_path: Path) -> None:
    write_demo(tmp_path / "mics.mcap", n_mics=2, audio_channels=1)
    with pytest.raises(DatasetError, match="audio has 1 channels, the 'tactilecli.demo' metadata says n_mics 2"):
        ingest_demos([tmp_path / "mics.mcap"], tmp_path / "o1")
    write_demo(tmp_path / "noinfo.mcap", audio_info=False)
    with pytest.raises(RecordingError, match="no usable audio info"):
        ingest_demos([tmp_path / "noinfo.mcap"], tmp_path / "o2")
    write_demo(tmp_path / "short.mcap", commands=N - 1)
    with pytest.raises(DatasetError, match=f"/franka/joint_commands has {N - 1} messages, expected {N}"):
        ingest_demos([tmp_path / "short.mcap"], tmp_path / "o3")
    assert not list(tmp_path.glob("o*"))
