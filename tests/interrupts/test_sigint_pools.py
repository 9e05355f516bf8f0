"""Ctrl-C on every command that runs a worker pool (``--jobs 2``): real SIGINTs to real processes.

The signal goes to the whole process group, as a terminal's Ctrl-C does, once the workers are
busy. Each command must exit 130 with one ``interrupted`` line and no traceback, leave no process
of its group behind and no staging or partial file in its output.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.dataset import recordings
from tests.train.synth import make_dataset

TACTILECLI = Path(sys.executable).with_name("tactilecli")
READY_TIMEOUT_S = 120.0   # a loaded 2-core box: spawning workers that import torch takes a while
EXIT_TIMEOUT_S = 60.0     # generous bound so a hang fails the test instead of blocking the suite


def _group_pids(pgid: int) -> list[int]:
    """Processes whose process group is ``pgid`` (from /proc: no psutil needed)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] != "Z" and int(fields[2]) == pgid:  # state, ppid, pgrp
            pids.append(int(entry))
    return pids


def _workers(pgid: int, leader: int) -> list[int]:
    out = []
    for pid in _group_pids(pgid):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if pid != leader and b"spawn_main" in cmd:
            out.append(pid)
    return out


def _leftovers(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*")
                  if ".partial" in p.name or ".staging" in p.name)


def _interrupt(args: list[str], cwd: Path, ready: Callable[[], bool], *, signals: int = 1) -> tuple[int, str]:
    """Start ``tactilecli ARGS`` in its own group, SIGINT the group once ``ready()``; (exit code, stderr)."""
    if not TACTILECLI.exists():
        pytest.fail(f"{TACTILECLI} missing: install the package (make venv)")
    env = {**os.environ, "COLUMNS": "100", "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([str(TACTILECLI), *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    pgid = proc.pid
    t0 = time.monotonic()
    try:
        deadline = t0 + READY_TIMEOUT_S
        while not (len(_workers(pgid, proc.pid)) >= 2 and ready()):
            if proc.poll() is not None:
                out, err = proc.communicate()
                pytest.fail(f"exited {proc.returncode} before its workers were busy:\n{err.decode()}")
            if time.monotonic() > deadline:
                pytest.fail("workers never became busy")
            time.sleep(0.05)
        t_ready = time.monotonic()
        for k in range(signals):
            os.killpg(pgid, signal.SIGINT)
            if k + 1 < signals:
                time.sleep(0.3)
        _, err = proc.communicate(timeout=EXIT_TIMEOUT_S)
        print(f"{args[:2]}: busy after {t_ready - t0:.1f} s, exited {time.monotonic() - t_ready:.1f} s after SIGINT")
    except BaseException:
        os.killpg(pgid, signal.SIGKILL)
        proc.communicate()
        raise
    # the group empties once the parent is gone (the resource tracker follows it on EOF)
    deadline = time.monotonic() + 30.0
    while _group_pids(pgid) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = _group_pids(pgid)
    if left:
        os.killpg(pgid, signal.SIGKILL)
    assert not left, f"processes left in the group: {left}"
    return proc.returncode, err.decode()


def _check(rc: int, err: str) -> None:
    assert rc == 130, err
    assert "Traceback" not in err and "Error" not in err, err
    assert [line for line in err.splitlines() if line.strip() == "interrupted"] == ["interrupted"], err


def _has(root: Path, pattern: str) -> Callable[[], bool]:
    return lambda: any(root.glob(pattern))


@pytest.mark.parametrize("signals", [1, 2])
def test_world_benchmark(tmp_path: Path, signals: int) -> None:
    out = tmp_path / "bench"
    # busy: a trial being written, or one already renamed into place (on a loaded box the 50 ms
    # polls can miss every short-lived partial file of a 45 s build); the build is still running
    rc, err = _interrupt(["world", "benchmark", "--out", str(out), "--preset", "small", "--jobs", "2"], tmp_path,
                         lambda: any(out.rglob("*.mcap.partial")) or any(out.rglob("*.mcap")), signals=signals)
    _check(rc, err)
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("signals", [1, 2])
def test_world_demos(tmp_path: Path, signals: int) -> None:
    out = tmp_path / "demos"
    rc, err = _interrupt(["world", "demos", "pour", "--out", str(out), "--episodes", "6", "--jobs", "2",
                          "--image-size", "16"], tmp_path, _has(out, "*.mcap.partial"), signals=signals)
    _check(rc, err)
    assert _leftovers(tmp_path) == []
    assert not (out / "demos.json").exists()


def test_ingest(tmp_path: Path) -> None:
    src = tmp_path / "rec"
    src.mkdir()
    first = recordings.write(src / "t00.mcap", recordings.Spec(duration_s=40.0, trial_id="t00"))
    for k in range(1, 12):
        shutil.copyfile(first, src / f"t{k:02d}.mcap")  # same content, twelve inputs: the workers stay busy
    out = tmp_path / "ds"
    rc, err = _interrupt(["ingest", str(src), "--out", str(out), "--jobs", "2"], tmp_path,
                         _has(tmp_path, ".ds.staging-*/t*"))
    _check(rc, err)
    assert _leftovers(tmp_path) == []
    assert not out.exists()


def test_experiment(tmp_path: Path) -> None:
    ds = make_dataset(tmp_path / "ds", per_config={"train": 2, "seen": 1, "unseen": 1}, windows_per_ep=2)
    out = tmp_path / "exp"
    rc, err = _interrupt(["experiment", "full", str(ds), "--out", str(out), "--seeds", "0-5", "--preset", "tiny",
                          "--jobs", "2"], tmp_path, _has(out, "runs/*/seed*/*"))
    _check(rc, err)
    assert _leftovers(tmp_path) == []
    assert not (out / "experiment.json").exists()
