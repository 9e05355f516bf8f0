"""``--json``: stdout is exactly one JSON document, progress and human lines stay on stderr, no bar.

Each command that has ``--json`` runs as a user runs it (the console script in a subprocess) on
tiny inputs: the fixture recording, a synthetic dataset store, a synthetic demonstration dataset.
The policy commands train and roll out the tiny model in the real scene (about a minute together).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from tests.policy.conftest import TINY, write_demoset
from tests.train.synth import make_dataset

TACTILECLI = Path(sys.executable).with_name("tactilecli")
ROOT = Path(__file__).resolve().parents[2]
RECORDING = ROOT / "fixtures" / "recordings" / "tactilecli_trial.mcap"
#: What a Rich progress bar draws: none of it may appear under --json.
BAR = "━"


def _json_run(*args: str, cwd: Path) -> Any:
    env = {**os.environ, "COLUMNS": "100", "OMP_NUM_THREADS": "1"}
    r = subprocess.run([str(TACTILECLI), *args, "--json"], capture_output=True, text=True, cwd=cwd, env=env,
                       timeout=600)
    assert r.returncode == 0, (args, r.stderr)
    assert BAR not in r.stderr, (args, "a progress bar under --json", r.stderr)
    return json.loads(r.stdout)  # one document: any other text on stdout fails here


def _tiny_policy_sets() -> list[str]:
    args: list[str] = []
    for section, values in TINY.items():
        for k, v in values.items():
            v = 1 if (section, k) == ("train", "epochs") else v
            args += ["--set", f"{section}.{k}={json.dumps(list(v) if isinstance(v, tuple) else v)}"]
    return args


def test_recording_and_world_commands(tmp_path: Path) -> None:
    assert _json_run("world", "catalogue", cwd=tmp_path)["objects"]
    assert _json_run("inspect", str(RECORDING), cwd=tmp_path)["topics"]
    assert _json_run("ingest", str(RECORDING), "-o", str(tmp_path / "ds"), cwd=tmp_path)["n_trials"] == 1
    assert _json_run("world", "listen", str(RECORDING), "-o", str(tmp_path / "a.wav"), cwd=tmp_path)["channels"] >= 1


def test_devices_json_or_one_error_line(tmp_path: Path) -> None:
    r = subprocess.run([str(TACTILECLI), "devices", "--json"], capture_output=True, text=True, cwd=tmp_path,
                       timeout=120)
    if r.returncode == 0:
        assert json.loads(r.stdout)["kind"] == "devices"
    else:  # no PortAudio on this machine: the error is on stderr, stdout stays empty
        assert r.stdout == "" and r.stderr.startswith("error: "), r.stderr


@pytest.mark.slow
def test_representation_commands(tmp_path: Path) -> None:
    ds = make_dataset(tmp_path / "ds", per_config={"train": 2, "seen": 1, "unseen": 1}, windows_per_ep=2)
    run = tmp_path / "run"
    assert _json_run("train-rep", str(ds), "-o", str(run), "--preset", "tiny", "--epochs", "1", cwd=tmp_path)["run"]
    assert "accuracy" in _json_run("evaluate", str(run), str(ds), cwd=tmp_path)
    assert Path(_json_run("embed", str(run), str(ds), cwd=tmp_path)["path"]).is_file()
    assert _json_run("probe", str(ds), cwd=tmp_path)["rows"]
    assert _json_run("report", str(run), "-o", str(tmp_path / "report"), "--format", "md", cwd=tmp_path)["index"]


@pytest.mark.slow
def test_policy_commands(tmp_path: Path) -> None:
    demos = write_demoset(tmp_path / "demos", episodes=1, steps=10, idle=2)
    run = tmp_path / "run"
    doc = _json_run("train-policy", str(demos), "--context", "none", "-o", str(run), "--no-vibro",
                    *_tiny_policy_sets(), cwd=tmp_path)
    assert doc["kind"] == "train-policy"
    doc = _json_run("evaluate-policy", str(run), "rearrange", "--episodes", "1", cwd=tmp_path)
    assert doc["kind"] == "policy-evaluation"
    doc = _json_run("policy-experiment", "rearrange", str(demos), "--seeds", "0", "-o", str(tmp_path / "exp"),
                    "--variants", "none", "--episodes", "1", *_tiny_policy_sets(), cwd=tmp_path)
    assert doc["kind"] == "policy-experiment" and [v["name"] for v in doc["variants"]] == ["none"]
