from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file

from tactilecli.errors import ConfigError, ModelError
from tactilecli.policy import load_policy, train_policy
from tests.policy.conftest import TINY


def _overrides(epochs: int, steps: int = 4) -> dict:
    ov = json.loads(json.dumps(TINY))
    ov["train"].update(epochs=epochs, max_steps_per_epoch=steps)
    return ov


def test_run_folder_layout(oracle_run: Path) -> None:
    cfg = json.loads((oracle_run / "config.json").read_text())
    assert cfg["kind"] == "policy" and cfg["policy"]["context"] == "oracle"
    assert cfg["policy"]["model"]["context_dim"] == 384 and cfg["rep"] is None
    assert set(cfg["normalizer"]["low"]) == {"qpos", "action", "object_xyz"}
    assert not set(cfg["split"]["train_segments"]) & set(cfg["split"]["val_segments"])
    metrics = json.loads((oracle_run / "metrics.json").read_text())
    assert metrics["kind"] == "train-policy" and [e["epoch"] for e in metrics["epochs"]] == [1, 2]
    for e in metrics["epochs"]:
        assert np.isfinite(e["loss"]) and e["val_l1"] is not None and e["samples_per_s"] > 0
    for name in ("model.safetensors", "context.safetensors", "checkpoints/last.safetensors", "checkpoints/last.json"):
        assert (oracle_run / name).is_file(), name
    assert not list(oracle_run.rglob("*.partial*"))
    policy = load_policy(oracle_run)
    assert policy.config.model.n_decoder_layers == 2


@pytest.mark.slow
def test_training_reduces_the_loss(tmp_path: Path, demoset: Path) -> None:
    m = train_policy(demoset, tmp_path / "run", context="none", overrides=_overrides(5, 5))
    l1 = [e["l1"] for e in m["epochs"]]
    assert l1[-1] < 0.8 * l1[0]


def test_out_must_be_new_and_resume_needs_a_run(tmp_path: Path, demoset: Path) -> None:
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "x").write_text("x")
    with pytest.raises(ConfigError, match="busy: folder exists and is not empty"):
        train_policy(demoset, tmp_path / "busy", context="none", overrides=TINY)
    with pytest.raises(ModelError, match="--resume: .* holds no policy run"):
        train_policy(demoset, tmp_path / "fresh", context="none", overrides=TINY, resume=True)
    with pytest.raises(ConfigError, match="--context 'label'"):
        train_policy(demoset, tmp_path / "c", context="label", overrides=TINY)


def test_batch_larger_than_data_is_refused(tmp_path: Path, demoset: Path) -> None:
    ov = _overrides(1)
    ov["train"]["batch_size"] = 100_000
    with pytest.raises(ModelError, match="expected at least one batch of --batch-size 100000"):
        train_policy(demoset, tmp_path / "r", context="none", overrides=ov)


def test_load_policy_errors(tmp_path: Path, oracle_run: Path) -> None:
    with pytest.raises(ModelError, match="config.json: missing"):
        load_policy(tmp_path)
    run = tmp_path / "copy"
    shutil.copytree(oracle_run, run)
    (run / "model.safetensors").unlink()
    with pytest.raises(ModelError, match="not finished training"):
        load_policy(run)
    doc = json.loads((run / "config.json").read_text())
    doc["policy"]["model"]["dim"] = 64
    doc["policy"]["model"]["n_heads"] = 2
    (run / "config.json").write_text(json.dumps(doc))
    shutil.copy(oracle_run / "model.safetensors", run / "model.safetensors")
    with pytest.raises(ModelError, match="weights do not fit the configured model"):
        load_policy(run)


def _train_cmd(demoset: Path, out: Path, overrides: dict, *extra: str) -> list[str]:
    return [sys.executable, "-m", "tactilecli.policy.train", str(demoset), "--out", str(out), "--context", "none",
            "--overrides", json.dumps(overrides), *extra]


def _env() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(Path(__file__).resolve().parents[2])}


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_weights(tmp_path: Path, demoset: Path) -> None:
    ov = _overrides(12, 3)
    ref = tmp_path / "ref"
    subprocess.run(_train_cmd(demoset, ref, ov), check=True, env=_env(), capture_output=True)
    run = tmp_path / "run"
    proc = subprocess.Popen(_train_cmd(demoset, run, ov), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    last = run / "checkpoints" / "last.json"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if last.is_file() and json.loads(last.read_text())["epoch"] >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, f"training ended before it could be killed: {proc.stderr.read().decode()[-500:]}"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = json.loads(last.read_text())["epoch"]
    assert not (run / "model.safetensors").exists() and killed_at < 11
    subprocess.run(_train_cmd(demoset, run, ov, "--resume"), check=True, env=_env(), capture_output=True)
    metrics = json.loads((run / "metrics.json").read_text())
    assert [e["epoch"] for e in metrics["epochs"]] == list(range(1, 13))
    a, b = load_file(str(ref / "model.safetensors")), load_file(str(run / "model.safetensors"))
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-6, err_msg=k)


@pytest.mark.slow
def test_ddp_with_two_cpu_processes(tmp_path: Path, demoset: Path) -> None:
    torchrun = Path(sys.executable).with_name("torchrun")
    if not torchrun.exists():
        pytest.fail(f"{torchrun} missing: torch's launcher ships with torch")
    ov = _overrides(1, 2)
    cmd = [str(torchrun), "--standalone", "--nproc-per-node", "2", "-m", "tactilecli.policy.train", str(demoset),
           "--out", str(tmp_path / "ddp"), "--context", "none", "--overrides", json.dumps(ov)]
    res = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    metrics = json.loads((tmp_path / "ddp" / "metrics.json").read_text())
    assert metrics["world_size"] == 2 and len(metrics["epochs"]) == 1
    assert load_policy(tmp_path / "ddp").model is not None


def test_checkpoint_state_travels_with_its_weights(tmp_path: Path) -> None:
    """A kill between the two renames leaves a new last.safetensors beside an old last.json:
    resume must take the epoch stored with the weights, not the stale copy."""
    import torch

    from tactilecli.policy.checkpoint import load_checkpoint, save_checkpoint

    torch.manual_seed(0)
    net = torch.nn.Linear(3, 2)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    net(torch.randn(4, 3)).sum().backward()
    opt.step()
    save_checkpoint(tmp_path, net, opt, epoch=1, metrics=[{"epoch": 0}, {"epoch": 1}])
    stale = (tmp_path / "checkpoints" / "last.json").read_text()
    opt.step()
    save_checkpoint(tmp_path, net, opt, epoch=2, metrics=[{"epoch": 0}, {"epoch": 1}, {"epoch": 2}])
    (tmp_path / "checkpoints" / "last.json").write_text(stale)  # the torn state
    net2 = torch.nn.Linear(3, 2)
    opt2 = torch.optim.Adam(net2.parameters(), lr=1e-3)
    epoch, metrics = load_checkpoint(tmp_path, net2, opt2)
    assert epoch == 2 and len(metrics) == 3
    assert torch.equal(net2.weight, net.weight)
    assert int(opt2.state_dict()["state"][0]["step"]) == 2
