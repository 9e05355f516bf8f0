"""Demonstration files: recorded by the expert, read back through ingest-demos (round trip)."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from tactilecli.dataset.demos import SEGMENT_COLUMNS, ingest_demos, open_demos
from tactilecli.errors import ConfigError, DatasetError
from tactilecli.scenes.record import record_demos, record_episode


@pytest.fixture(scope="module")
def pour_demos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("demos")
    record_demos("pour", out, episodes=2, objects="seen", seed=3, image_size=(32, 32))
    return out


def test_record_writes_mcap_and_index(pour_demos: Path) -> None:
    index = json.loads((pour_demos / "demos.json").read_text())
    assert index["format"] == "tactilecli-demos-index" and len(index["episodes"]) == 2
    files = sorted(pour_demos.glob("*.mcap"))
    assert [f.name for f in files] == [e["path"] for e in index["episodes"]]
    assert not list(pour_demos.glob("*.partial*"))
    from mcap.reader import make_reader

    with open(files[0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        counts = {c.topic: summary.statistics.channel_message_counts[cid] for cid, c in summary.channels.items()}
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    n = index["episodes"][0]["n_steps"]
    for topic in ("/franka/joint_states", "/franka/joint_commands", "/camera/ext/image/compressed",
                  "/camera/wrist/image/compressed", "/task/target"):
        assert counts[topic] == n
    assert counts["/tactile/audio"] >= n * 2940 // 1024
    assert counts["/task/strategy"] == 1
    assert meta["tactilecli.trial"]["driver"] == "scene-sim"
    demo = meta["tactilecli.demo"]
    assert demo["task"] == "pour" and json.loads(demo["image_size"]) == [32, 32]
    objects = json.loads(demo["objects_json"])
    assert objects[0]["world"]["object_id"] == objects[0]["object_id"].split(":")[0]


def test_demo_recording_starts_at_its_first_stamp(pour_demos: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = sorted(pour_demos.glob("*.mcap"))[0]
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        stats = reader.get_summary().statistics
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        log_times, stamps = [], []
        for _s, _c, msg, ros in reader.iter_decoded_messages():
            log_times.append(msg.log_time)
            if hasattr(ros, "header"):
                stamps.append(ros.header.stamp.sec * 10**9 + ros.header.stamp.nanosec)
    assert stats.message_start_time == min(stamps) == min(log_times)
    assert meta["tactilecli.trial_end"] == {"status": "complete", "last_stamp_ns": str(stats.message_end_time)}


@pytest.mark.slow
def test_same_seed_gives_identical_files(pour_demos: Path, tmp_path: Path) -> None:
    entry = record_episode("pour", tmp_path, objects="seen", seed=3, episode=1, image_size=(32, 32))
    a = hashlib.sha256((tmp_path / str(entry["path"])).read_bytes()).hexdigest()
    b = hashlib.sha256((pour_demos / str(entry["path"])).read_bytes()).hexdigest()
    assert a == b


def test_ingest_round_trip(pour_demos: Path, tmp_path: Path) -> None:
    out = tmp_path / "demoset"
    manifest = ingest_demos([pour_demos], out)
    assert manifest["format"] == "tactilecli-demos" and manifest["rate_hz"] == 15
    assert manifest["image_size"] == [32, 32] and manifest["n_mics"] == 2
    d = open_demos(out)
    seg: pd.DataFrame = d["segments"]
    assert list(seg.columns) == list(SEGMENT_COLUMNS)
    assert len(seg) == manifest["n_segments"] == 2  # one object per pour episode
    s = manifest["n_steps"]
    assert d["qpos"].shape == (s, 8) and d["action"].shape == (s, 8)
    assert d["ext"].shape == (s, 32, 32, 3) and d["wrist"].dtype == np.uint8
    assert d["mel"].shape == (s, 2, 64, 139)
    # contiguous segments in order, covering every step
    assert seg["first_step"].tolist() == [0, int(seg["n_steps"].iloc[0])]
    assert int(seg["n_steps"].sum()) == s
    index = json.loads((pour_demos / "demos.json").read_text())
    assert seg["strategy"].tolist() == [e["strategies"][0] for e in index["episodes"]]
    assert seg["expert_success"].tolist() == [e["overall_success"] for e in index["episodes"]]
    # gripper width (m), not one finger's travel; the segment starts from the home posture
    q = np.asarray(d["qpos"])
    assert 0.07 < q[0, 7] <= 0.0801 and abs(q[0, 3] + 2.2) < 0.01
    # ends with at least 40 idle steps (a policy chunk of 32 fits): the action repeats the last target
    last = int(seg["n_steps"].iloc[0]) - 1
    for k in range(1, 40):
        np.testing.assert_array_equal(d["action"][last], d["action"][last - k])
    # ... in the parked posture, not the home posture it starts from: with both the same, a
    # state-only policy cannot tell "about to start" from "finished" (it learnt to stay at home)
    from tactilecli.scenes.build import DONE_Q, HOME_Q

    np.testing.assert_allclose(d["action"][last, :7], DONE_Q, atol=1e-6)
    np.testing.assert_allclose(q[last, :7], DONE_Q, atol=0.02)
    np.testing.assert_allclose(q[0, :7], HOME_Q, atol=0.02)
    assert np.abs(np.subtract(DONE_Q, HOME_Q)).max() > 0.3
    # the per-step /task/target is kept: the object's centre, first value in the segment table
    tgt = np.asarray(d["target"])
    assert tgt.shape == (s, 3) and tgt.dtype == np.float32
    np.testing.assert_allclose(tgt[0], seg[["object_x", "object_y", "object_z"]].to_numpy()[0], atol=1e-6)
    assert np.ptp(tgt[: int(seg["n_steps"].iloc[0]), 2]) > 0.05  # it follows the carried object
    # the expert's targets lead the measured joints by about one step
    a = np.asarray(d["action"])
    assert np.abs(a[1:50, :7] - q[2:51, :7]).mean() < np.abs(a[1:50, :7] - q[1:50, :7]).mean() + 0.01
    stats = json.loads((out / "stats.json").read_text())
    assert set(stats) == {"qpos", "action", "object_xyz"} and len(stats["qpos"]["min"]) == 8
    assert np.isfinite(np.asarray(d["mel"])).all()


def test_ingest_errors(tmp_path: Path, pour_demos: Path) -> None:
    with pytest.raises(DatasetError, match="no such file"):
        ingest_demos([tmp_path / "missing"], tmp_path / "o")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(DatasetError, match="no .mcap"):
        ingest_demos([empty], tmp_path / "o")
    # an MCAP that is not a demonstration (no tactilecli.demo record)
    from tactilecli.recording import RecordingWriter

    other = tmp_path / "other.mcap"
    with RecordingWriter(other) as w:
        w.write_joint_state(0, ["a"], [0.0])
    with pytest.raises(DatasetError, match="tactilecli.demo"):
        ingest_demos([other], tmp_path / "o")
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not an mcap at all")
    with pytest.raises(Exception) as info:
        ingest_demos([garbage], tmp_path / "o")
    assert "garbage.mcap" in str(info.value)
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "x.txt").write_text("x")
    with pytest.raises(DatasetError, match="not a demo dataset"):
        ingest_demos([pour_demos], taken)
    with pytest.raises(DatasetError, match="no manifest.json"):
        open_demos(taken)


def test_action_noise_perturbs_the_arm_and_keeps_the_clean_targets(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    data = {}
    for noise in (0.0, 0.02):
        demos = tmp_path / f"demos{noise}"
        index = record_demos("pour", demos, episodes=1, seed=3, image_size=(16, 16), render=False,
                             action_noise_rad=noise)
        assert index["action_noise_rad"] == noise
        with open(demos / str(index["episodes"][0]["path"]), "rb") as f:
            meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
        assert float(meta["tactilecli.demo"]["action_noise_rad"]) == noise
        ingest_demos([demos], tmp_path / f"ds{noise}")
        d = open_demos(tmp_path / f"ds{noise}")
        data[noise] = (np.asarray(d["action"]), np.asarray(d["qpos"]))
    (a0, q0), (a1, q1) = data[0.0], data[0.02]
    assert a0.shape == a1.shape  # the same plan, step for step
    # the recorded actions stay the expert's targets: the free moves are planned, only the per-step
    # IK of the upright carry starts from the arm's posture and follows it a little
    diff = np.abs(a1 - a0)
    assert np.median(diff) < 1e-5 and diff.max() < 0.02
    # while the arm executed noisy targets: it strays from the clean run and from its own targets
    assert np.abs(q1[:, :7] - q0[:, :7]).mean() > 0.004
    lag0, lag1 = (np.abs(a[1:-1, :7] - q[2:, :7]).mean() for a, q in ((a0, q0), (a1, q1)))
    assert lag1 > lag0 + 0.003
    np.testing.assert_array_equal(a0[:, 7], a1[:, 7])  # the gripper is left alone


def test_record_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="--episodes 0"):
        record_demos("pour", tmp_path, episodes=0)
    with pytest.raises(ConfigError, match="--objects 'new'"):
        record_demos("pour", tmp_path, episodes=1, objects="new")
    with pytest.raises(ConfigError, match="task 'juggle'"):
        record_demos("juggle", tmp_path, episodes=1)
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(ConfigError, match="not a folder"):
        record_demos("pour", f, episodes=1)
    for bad in (-0.01, 0.5):
        with pytest.raises(ConfigError, match=f"--action-noise {bad}: expected a joint-target noise std between 0 "
                                              "and 0.1 rad"):
            record_demos("pour", tmp_path / "d", episodes=1, action_noise_rad=bad)


def test_cli_error_paths(tmp_path: Path) -> None:
    from tactilecli.cli.main import app

    runner = CliRunner()
    r = runner.invoke(app, ["world", "demos", "juggle", "--out", str(tmp_path / "d")])
    assert r.exit_code == 1 and "task 'juggle'" in r.output
    r = runner.invoke(app, ["world", "demos", "pour", "--episodes", "0", "--out", str(tmp_path / "d")])
    assert r.exit_code == 1 and "--episodes '0': expected an integer >= 1" in r.output
    r = runner.invoke(app, ["world", "demos", "pour", "--objects", "odd", "--out", str(tmp_path / "d")])
    assert r.exit_code == 1 and "--objects 'odd'" in r.output
    r = runner.invoke(app, ["world", "demos", "pour", "--action-noise", "0.5", "--out", str(tmp_path / "d")])
    assert r.exit_code == 1 and "--action-noise 0.5: expected a joint-target noise std" in r.output
    assert not (tmp_path / "d").exists()  # checked before anything is written
    r = runner.invoke(app, ["ingest-demos", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")])
    assert r.exit_code == 1 and "no such file or folder" in r.output


@pytest.mark.slow
def test_cli_end_to_end_subprocess(tmp_path: Path) -> None:
    demos, dataset = tmp_path / "demos", tmp_path / "ds"
    cmd = [sys.executable, "-m", "tactilecli.cli.main"]
    r = subprocess.run([*cmd, "world", "demos", "open-box", "--episodes", "2", "--jobs", "2", "--image-size", "24",
                        "--out", str(demos), "--json"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    index = json.loads(r.stdout)
    assert len(index["episodes"]) == 2 and index["task"] == "open-box"
    r = subprocess.run([*cmd, "ingest-demos", str(demos), "--out", str(dataset), "--json"], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    manifest = json.loads(r.stdout)
    assert manifest["n_segments"] == 8  # four boxes per episode, one segment each
    seg = pd.read_parquet(dataset / "segments.parquet")
    assert sorted(seg["strategy"].unique()) == ["open", "skip"]
    assert (seg.groupby("episode_id")["strategy"].apply(lambda s: (s == "open").sum()) == 1).all()
