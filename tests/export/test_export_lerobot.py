"""`export lerobot` / `import lerobot`: the v3 layout read back with pyarrow/PyAV, the round trip, errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from tactilecli.errors import ConfigError, DatasetError
from tactilecli.export.lerobot import CAMERA_KEYS, MEL_KEY, export_lerobot, import_lerobot

CLI = [sys.executable, "-m", "tactilecli.cli.main"]


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 99.0 if mse == 0 else 10 * np.log10(255.0**2 / mse)


@pytest.fixture(scope="module")
def exported(demos: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("lr") / "lr"
    export_lerobot(demos, out)
    return out


def test_demo_export_has_the_v3_layout(demos: Path, exported: Path) -> None:
    files = sorted(str(p.relative_to(exported)) for p in exported.rglob("*") if p.is_file())
    assert files == [
        "data/chunk-000/file-000.parquet",
        "meta/episodes/chunk-000/file-000.parquet",
        "meta/info.json", "meta/stats.json", "meta/tasks.parquet",
        "videos/observation.images.ext/chunk-000/file-000.mp4",
        "videos/observation.images.wrist/chunk-000/file-000.mp4",
    ]
    info = json.loads((exported / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 15
    assert info["total_episodes"] == 3 and info["total_frames"] == 7 + 8 + 9 and info["total_tasks"] == 2
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    f = info["features"]
    assert f["observation.state"] == {"dtype": "float32", "shape": [8], "names": [*(f"fr3_joint{i}" for i in range(1, 8)),
                                                                                   "gripper_width"]}
    assert f[MEL_KEY]["shape"] == [2, 64, 139]
    assert f["observation.target"] == {"dtype": "float32", "shape": [3], "names": ["x", "y", "z"]}
    cam = f[CAMERA_KEYS["ext"]]
    assert cam["dtype"] == "video" and cam["shape"] == [24, 32, 3]
    assert cam["info"]["video.codec"] == "h264" and cam["info"]["video.fps"] == 15
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert f[key]["shape"] == [1]
    tasks = pd.read_parquet(exported / "meta" / "tasks.parquet")
    assert tasks.index.name == "task" and tasks["task_index"].to_dict() == {"pour": 0, "recycle": 1}


def test_demo_export_frames_episodes_and_stats(demos: Path, exported: Path) -> None:
    src_q = np.load(demos / "qpos.npy")
    src_mel = np.load(demos / "mel.npy")
    data = pq.read_table(exported / "data" / "chunk-000" / "file-000.parquet")
    assert data.num_rows == 24 and pq.ParquetFile(exported / "data" / "chunk-000" / "file-000.parquet").num_row_groups == 3
    state = np.stack(data.column("observation.state").to_numpy(zero_copy_only=False))
    np.testing.assert_array_equal(state, src_q)
    mel = np.asarray(data.column(MEL_KEY).to_pylist(), np.float32)
    np.testing.assert_array_equal(mel, src_mel)
    assert data.column("episode_index").to_pylist() == [0] * 7 + [1] * 8 + [2] * 9
    assert data.column("frame_index").to_pylist()[7:10] == [0, 1, 2]
    np.testing.assert_allclose(data.column("timestamp").to_numpy()[7:10], [0, 1 / 15, 2 / 15], rtol=1e-6)
    assert data.column("task_index").to_pylist() == [0] * 15 + [1] * 9
    eps = pd.read_parquet(exported / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    assert eps["dataset_from_index"].tolist() == [0, 7, 15] and eps["dataset_to_index"].tolist() == [7, 15, 24]
    assert eps["length"].tolist() == [7, 8, 9]
    assert [list(t) for t in eps["tasks"]] == [["pour"], ["pour"], ["recycle"]]
    key = CAMERA_KEYS["ext"]
    np.testing.assert_allclose(eps[f"videos/{key}/from_timestamp"], [0, 7 / 15, 15 / 15])
    np.testing.assert_allclose(eps[f"videos/{key}/to_timestamp"], [7 / 15, 15 / 15, 24 / 15])
    # labels and object context per episode
    assert eps["content"].tolist() == ["liquid", "empty", "granular"]
    assert eps["expert_success"].tolist() == [True, False, True]
    np.testing.assert_allclose(eps["object_x"], [0.4, 0.5, 0.6])
    stats = json.loads((exported / "meta" / "stats.json").read_text())
    s = stats["observation.state"]
    np.testing.assert_allclose(s["mean"], src_q.astype(np.float64).mean(0), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(s["std"], src_q.astype(np.float64).std(0), rtol=1e-6)
    np.testing.assert_allclose(s["min"], src_q.min(0), rtol=1e-6)
    assert s["count"] == [24]
    # quantiles aggregate as LeRobot does: lowest (q <= 50) / highest (q > 50) episode value
    first = src_q[:7].astype(np.float64)
    assert np.all(np.asarray(s["q01"]) <= np.quantile(first, 0.01, axis=0) + 1e-12)
    ext = np.load(demos / "ext.npy")
    im = stats[key]
    assert np.asarray(im["mean"]).shape == (3, 1, 1)
    np.testing.assert_allclose(np.asarray(im["mean"]).ravel(), ext.reshape(-1, 3).mean(0) / 255.0, rtol=1e-6)
    assert eps["stats/observation.state/mean"].iloc[1].tolist() == pytest.approx(src_q[7:15].astype(np.float64).mean(0))


def test_video_frames_decode_close_to_the_source(demos: Path, exported: Path) -> None:
    import av

    ext = np.load(demos / "ext.npy")
    with av.open(str(exported / "videos" / CAMERA_KEYS["ext"] / "chunk-000" / "file-000.mp4")) as f:
        frames = [fr.to_ndarray(format="rgb24") for fr in f.decode(video=0)]
    assert len(frames) == 24
    assert min(psnr(a, b) for a, b in zip(frames, ext)) >= 35.0


def test_round_trip_is_lossless_up_to_video_compression(demos: Path, exported: Path, tmp_path: Path) -> None:
    back = tmp_path / "back"
    summary = import_lerobot(exported, back)
    assert summary["n_segments"] == 3 and summary["filled_columns"] == []
    for name in ("qpos", "action", "mel", "target"):
        np.testing.assert_array_equal(np.load(back / f"{name}.npy"), np.load(demos / f"{name}.npy"))
    for name in ("ext", "wrist"):
        a, b = np.load(demos / f"{name}.npy"), np.load(back / f"{name}.npy")
        assert a.shape == b.shape and min(psnr(x, y) for x, y in zip(a, b)) >= 35.0
    src, got = pd.read_parquet(demos / "segments.parquet"), pd.read_parquet(back / "segments.parquet")
    pd.testing.assert_frame_equal(got[list(src.columns)], src, check_dtype=False)
    manifest = json.loads((back / "manifest.json").read_text())
    assert manifest["format"] == "tactilecli-demos" and manifest["rate_hz"] == 15 and manifest["image_size"] == [24, 32]
    from tactilecli.policy.data import open_demos

    assert len(open_demos(back).segments) == 3  # the policy's reader accepts it


def test_images_option_is_exact_both_ways(tmp_path: Path) -> None:
    from tests.export.conftest import write_demos

    demos = write_demos(tmp_path / "odd", size=(25, 33), target=False)  # odd sizes, no target.npy
    out = tmp_path / "img"
    summary = export_lerobot(demos, out, images=True)
    assert summary["cameras"] == {CAMERA_KEYS["ext"]: "image", CAMERA_KEYS["wrist"]: "image"}
    assert not (out / "videos").exists()
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["video_path"] is None and info["features"][CAMERA_KEYS["wrist"]]["dtype"] == "image"
    assert "observation.target" not in info["features"]
    import_lerobot(out, tmp_path / "back")
    for name in ("ext", "wrist"):
        np.testing.assert_array_equal(np.load(tmp_path / "back" / f"{name}.npy"), np.load(demos / f"{name}.npy"))
    assert not (tmp_path / "back" / "target.npy").exists()
    # and odd sizes go to video too (yuv444p)
    export_lerobot(demos, tmp_path / "vid")
    import_lerobot(tmp_path / "vid", tmp_path / "vback")
    a, b = np.load(demos / "ext.npy"), np.load(tmp_path / "vback" / "ext.npy")
    assert min(psnr(x, y) for x, y in zip(a, b)) >= 35.0


def test_fps_takes_every_kth_step_and_rejects_non_divisors(demos: Path, tmp_path: Path) -> None:
    s = export_lerobot(demos, tmp_path / "five", fps=5)
    assert s["fps"] == 5 and s["n_frames"] == 3 + 3 + 3  # ceil(7/3), ceil(8/3), ceil(9/3)
    data = pq.read_table(tmp_path / "five" / "data" / "chunk-000" / "file-000.parquet")
    state = np.stack(data.column("observation.state").to_numpy(zero_copy_only=False))
    np.testing.assert_array_equal(state[:3], np.load(demos / "qpos.npy")[[0, 3, 6]])
    with pytest.raises(ConfigError, match=r"--fps 4: .* at 15 Hz; expected a rate that divides it \(15, 5, 3, 1\)"):
        export_lerobot(demos, tmp_path / "bad", fps=4)
    assert not (tmp_path / "bad").exists()


def test_exploration_export_is_four_hz_windows(explorations: Path, tmp_path: Path) -> None:
    out = tmp_path / "explore"
    s = export_lerobot(explorations, out)
    assert s["kind"] == "explorations" and s["fps"] == 4 and s["n_episodes"] == 2 and s["n_frames"] == 11
    info = json.loads((out / "meta" / "info.json").read_text())
    f = info["features"]
    assert f["observation.wrench"]["shape"] == [50, 6] and f["observation.velocity"]["shape"] == [50, 3]
    assert f[MEL_KEY]["shape"] == [2, 64, 69] and f["ep"]["dtype"] == "string"
    assert info["video_path"] is None and not (out / "videos").exists()
    data = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    assert data.column("ep").to_pylist()[:3] == ["swing", "shake", "tap_table"]
    assert data.column("valid").to_pylist()[:2] == [True, False]
    wrench = np.asarray(data.column("observation.wrench").to_pylist(), np.float32)
    np.testing.assert_array_equal(wrench, np.load(explorations / "wrench.npy"))
    np.testing.assert_allclose(data.column("timestamp").to_numpy()[:3], [0, 0.25, 0.5])
    eps = pd.read_parquet(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    assert eps["trial_id"].tolist() == ["bottle_a-s0", "can_b-s1"] and eps["length"].tolist() == [6, 5]
    assert eps["material"].tolist() == ["plastic", "metal"]
    stats = json.loads((out / "meta" / "stats.json").read_text())
    assert "ep" not in stats and np.asarray(stats["observation.wrench"]["mean"]).shape == (50, 6)


def test_export_errors(demos: Path, tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no such dataset folder"):
        export_lerobot(tmp_path / "missing", tmp_path / "o")
    other = tmp_path / "other"
    other.mkdir()
    (other / "manifest.json").write_text(json.dumps({"format": "something"}))
    with pytest.raises(DatasetError, match="format 'something'"):
        export_lerobot(other, tmp_path / "o")
    (other / "manifest.json").write_text("{not json")
    with pytest.raises(DatasetError, match="not valid JSON"):
        export_lerobot(other, tmp_path / "o")
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("mine")
    with pytest.raises(DatasetError, match="refusing to overwrite"):
        export_lerobot(demos, taken)
    assert (taken / "notes.txt").read_text() == "mine"
    with pytest.raises(ConfigError, match="--crf 60"):
        export_lerobot(demos, tmp_path / "o", crf=60)
    assert not list(tmp_path.glob("*.partial-*"))


def test_import_errors(exported: Path, tmp_path: Path) -> None:
    import shutil

    with pytest.raises(DatasetError, match="no such folder"):
        import_lerobot(tmp_path / "missing", tmp_path / "o")
    old = tmp_path / "old"
    shutil.copytree(exported, old)
    info = json.loads((old / "meta" / "info.json").read_text())
    info["codebase_version"] = "v2.1"
    (old / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="codebase_version 'v2.1' .*expected v3"):
        import_lerobot(old, tmp_path / "o")
    info["codebase_version"] = "v3.0"
    mel = info["features"].pop(MEL_KEY)
    (old / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="no feature 'observation.tactile.mel'.*--no-tactile"):
        import_lerobot(old, tmp_path / "o")
    s = import_lerobot(old, tmp_path / "zeros", no_tactile=True)
    assert not s["tactile"] and not np.load(tmp_path / "zeros" / "mel.npy").any()
    info["features"][MEL_KEY] = mel
    with pytest.raises(DatasetError, match="no camera feature 'cam_top' for ext"):
        import_lerobot(exported, tmp_path / "o", cameras={"ext": "cam_top", "wrist": CAMERA_KEYS["wrist"]})
    # a damaged video is one clear line
    (old / "meta" / "info.json").write_text(json.dumps(info))
    vid = old / "videos" / CAMERA_KEYS["ext"] / "chunk-000" / "file-000.mp4"
    vid.write_bytes(vid.read_bytes()[:200])
    with pytest.raises(DatasetError, match="file-000.mp4"):
        import_lerobot(old, tmp_path / "o")
    assert not (tmp_path / "o").exists() and not list(tmp_path.glob("o.partial-*"))


def test_cli_export_and_import(demos: Path, tmp_path: Path) -> None:
    env = {**os.environ, "COLUMNS": "200"}
    out = tmp_path / "lr"
    res = subprocess.run([*CLI, "export", "lerobot", str(demos), "--out", str(out), "--json"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    doc = json.loads(res.stdout)
    assert doc["n_episodes"] == 3 and doc["n_frames"] == 24 and doc["kind"] == "demos"
    res = subprocess.run([*CLI, "import", "lerobot", str(out), "--out", str(tmp_path / "back"), "--json"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert json.loads(res.stdout)["n_steps"] == 24
    res = subprocess.run([*CLI, "export", "lerobot", str(demos), "--out", str(tmp_path / "x"), "--fps", "7"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 1 and "error: --fps 7" in res.stderr and "Traceback" not in res.stderr
    res = subprocess.run([*CLI, "import", "lerobot", str(out), "--out", str(tmp_path / "y"), "--camera", "top"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 1 and "--camera 'top'" in res.stderr and "Traceback" not in res.stderr


def test_cli_starts_without_pyarrow_or_av() -> None:
    code = ("import sys; import tactilecli.cli.main; "
            "print(sorted(m for m in ('av', 'pyarrow') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "'av'" not in res.stdout


@pytest.mark.slow
def test_world_demos_through_lerobot_and_back(tmp_path: Path) -> None:
    """What `world demos` + `ingest-demos` produce exports, and imports back for the policy."""
    from tactilecli.dataset.demos import ingest_demos
    from tactilecli.policy.data import open_demos
    from tactilecli.scenes.record import record_demos

    record_demos("pour", tmp_path / "mcap", episodes=1, objects="seen", seed=3, image_size=(32, 32))
    demos = tmp_path / "demos"
    ingest_demos([tmp_path / "mcap"], demos)
    s = export_lerobot(demos, tmp_path / "lr")
    segments = pd.read_parquet(demos / "segments.parquet")
    assert s["n_episodes"] == len(segments) and s["n_frames"] == int(segments["n_steps"].sum())
    import_lerobot(tmp_path / "lr", tmp_path / "back")
    back = open_demos(tmp_path / "back")
    for name in ("qpos", "action", "mel"):
        np.testing.assert_array_equal(getattr(back, name), np.load(demos / f"{name}.npy"))
    for name in ("ext", "wrist"):
        a = np.load(demos / f"{name}.npy")
        assert min(psnr(x, y) for x, y in zip(a, getattr(back, name))) >= 35.0
    cols = ["segment_id", "task", "object_id", "content", "fill", "material", "rigidity", "n_steps", "first_step"]
    pd.testing.assert_frame_equal(back.segments[cols], segments[cols], check_dtype=False)


def test_files_roll_over_and_episodes_stay_whole(demos: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Past the size limits a new file-NNN starts; an episode never spans two files."""
    import tactilecli.export.lerobot as lerobot

    monkeypatch.setattr(lerobot, "DATA_FILE_MB", 0.5)   # one episode's frames (mel) is ~0.5 MB
    monkeypatch.setattr(lerobot, "VIDEO_FILE_MB", 0.001)
    out = tmp_path / "rolled"
    export_lerobot(demos, out)
    data_files = sorted(p.name for p in (out / "data" / "chunk-000").iterdir())
    assert data_files == ["file-000.parquet", "file-001.parquet", "file-002.parquet"]
    videos = sorted(p.name for p in (out / "videos" / CAMERA_KEYS["ext"] / "chunk-000").iterdir())
    assert len(videos) >= 2
    eps = pd.concat([pd.read_parquet(p) for p in sorted((out / "meta" / "episodes").rglob("*.parquet"))])
    assert eps["data/file_index"].tolist() == [0, 1, 2]
    for row in eps.itertuples(index=False):
        f = out / "data" / "chunk-000" / f"file-{row[eps.columns.get_loc('data/file_index')]:03d}.parquet"
        assert set(pq.read_table(f).column("episode_index").to_pylist()) == {row.episode_index}
    assert eps[f"videos/{CAMERA_KEYS['ext']}/from_timestamp"].iloc[-1] == 0.0  # starts its own video file
    import_lerobot(out, tmp_path / "back")
    np.testing.assert_array_equal(np.load(tmp_path / "back" / "qpos.npy"), np.load(demos / "qpos.npy"))
    a, b = np.load(demos / "wrist.npy"), np.load(tmp_path / "back" / "wrist.npy")
    assert min(psnr(x, y) for x, y in zip(a, b)) >= 35.0
