"""`tactilecli capture --driver franky --robot HOST` in a subprocess against embedded franky-sim."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tactilecli.recording import read_recording

pytestmark = pytest.mark.slow

CLI = [sys.executable, "-m", "tactilecli.cli.main"]


def test_capture_command_on_franky_sim_with_world(franky_sim, tmp_path: Path) -> None:
    cfg = tmp_path / "sim.json"
    cfg.write_text(json.dumps({"relative_dynamics_factor": 0.9, "world": True}))
    out = tmp_path / "cli.mcap"
    cmd = [*CLI, "capture", "--driver", "franky", "--robot", franky_sim.host, "--mic", "world",
           "--driver-config", str(cfg), "--object", "jar-01:liquid-half", "--eps", "tap_table", "--preset", "small",
           "--seed", "2", "--out", str(out), "--json"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env={**os.environ, "COLUMNS": "200"})
    assert res.returncode == 0, res.stderr[-3000:]
    doc = json.loads(res.stdout)
    assert doc["path"] == str(out) and doc["driver"] == "franky"
    rec = read_recording(out)
    dt = np.diff(rec.joints.stamps_ns) / 1e6
    assert np.median(dt) == pytest.approx(10.0, abs=0.5)
    assert [e.ep for e in rec.events] == ["tap_table", "tap_table"]
    assert rec.metadata["tactilecli.object"]["object_id"] == "jar-01"
    assert rec.metadata["tactilecli.trial"]["driver"] == "franky+world"
    assert np.abs(rec.wrench.values[:, 2]).max() > 0.5  # the world's jar of water weighs on the hand
    assert rec.audio.samples.shape[1] == 2 and np.abs(rec.audio.samples).max() > 0
    # and ingest reads it
    from tactilecli.dataset import ingest, open_dataset

    ingest([out], tmp_path / "ds")
    ds = open_dataset(tmp_path / "ds")
    assert ds.trials.shape[0] == 1 and ds.windows["valid"].sum() > 10


def test_capture_command_refuses_unsafe_schedule_before_moving(franky_sim, tmp_path: Path) -> None:
    cfg = tmp_path / "slow.yaml"
    cfg.write_text("limits:\n  max_joint_velocity_rad_s: 0.2\n")
    out = tmp_path / "refused.mcap"
    cmd = [*CLI, "capture", "--driver", "franky", "--robot", franky_sim.host, "--mic", "wav:/nonexistent.wav",
           "--driver-config", str(cfg), "--object", "jar-01", "--eps", "swing", "--out", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env={**os.environ, "COLUMNS": "300"})
    assert res.returncode == 1
    assert "no such file" in res.stderr  # the WAV microphone is checked before anything connects
    cmd[cmd.index("wav:/nonexistent.wav")] = "world"
    cfg.write_text("limits:\n  max_joint_velocity_rad_s: 0.2\nworld: true\n")
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env={**os.environ, "COLUMNS": "300"})
    assert res.returncode == 1, res.stderr
    assert "swing" in res.stderr and "max_joint_velocity_rad_s=0.2" in res.stderr and "refused before moving" in res.stderr
    assert not out.exists()
