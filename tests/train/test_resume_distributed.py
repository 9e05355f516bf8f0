"""--resume after a real kill reaches the uninterrupted result; torchrun with two CPU processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file

from tests.train.synth import make_dataset

ROOT = Path(__file__).resolve().parents[2]
OVERRIDES = {"epochs": 5, "threads": 1}

SCRIPT = """
import json, sys
from tactilecli.train import train_rep
train_rep(sys.argv[1], sys.argv[2], preset="tiny", seed=0, overrides=json.loads(sys.argv[3]),
          resume=sys.argv[4] == "1")
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("WORLD_SIZE", None)
    env.pop("RANK", None)
    return env


def _train(ds: Path, run: Path, resume: bool) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-c", SCRIPT, str(ds), str(run), json.dumps(OVERRIDES), "1" if resume else "0"],
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_result(tmp_path: Path) -> None:
    ds = make_dataset(tmp_path / "ds", per_config={"train": 3, "seen": 1}, windows_per_ep=2)
    ref = _train(ds, tmp_path / "ref", resume=False)
    assert ref.wait(timeout=600) == 0, ref.stderr.read().decode()[-2000:]

    run = tmp_path / "run"
    p = _train(ds, run, resume=False)
    last = run / "checkpoints" / "last.json"
    deadline = time.time() + 600
    while time.time() < deadline:
        if last.is_file() and json.loads(last.read_text())["epoch"] >= 2:
            break
        if p.poll() is not None:
            pytest.fail("training finished before it could be killed: " + p.stderr.read().decode()[-500:])
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert not (run / "model.safetensors").is_file(), "the run was killed before it finished"
    killed_at = json.loads(last.read_text())["epoch"]
    assert 2 <= killed_at < OVERRIDES["epochs"]

    q = _train(ds, run, resume=True)
    assert q.wait(timeout=600) == 0, q.stderr.read().decode()[-2000:]
    a = load_file(str(tmp_path / "ref" / "model.safetensors"))
    b = load_file(str(run / "model.safetensors"))
    for k in a:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-5, atol=1e-6, err_msg=k)
    ma = json.loads((tmp_path / "ref" / "metrics.json").read_text())["epochs"]
    mb = json.loads((run / "metrics.json").read_text())["epochs"]
    assert [e["epoch"] for e in mb] == [1, 2, 3, 4, 5]
    for x, y in zip(ma, mb):
        assert x["loss"] == pytest.approx(y["loss"], rel=1e-5)
        assert x["val_accuracy"] == y["val_accuracy"]


@pytest.mark.slow
def test_torchrun_two_cpu_processes(tmp_path: Path) -> None:
    ds = make_dataset(tmp_path / "ds", per_config={"train": 2, "seen": 1}, windows_per_ep=2)
    script = tmp_path / "ddp.py"
    script.write_text(
        "import sys\nfrom tactilecli.train import train_rep\n"
        "train_rep(sys.argv[1], sys.argv[2], preset='tiny', overrides={'epochs': 2, 'threads': 1})\n"
    )
    torchrun = Path(sys.executable).with_name("torchrun")
    cmd = [str(torchrun), "--standalone", "--nproc_per_node", "2", str(script), str(ds), str(tmp_path / "run")]
    r = subprocess.run(cmd, env=_env(), capture_output=True, timeout=600)
    assert r.returncode == 0, r.stderr.decode()[-3000:]
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["world_size"] == 2
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert [e["epoch"] for e in metrics["epochs"]] == [1, 2]
    assert (tmp_path / "run" / "model.safetensors").is_file()
