"""`tactilecli capture` as a user runs it: a real SIGINT and a real SIGKILL to the subprocess,
then `inspect` and `ingest` on what it left (the trial-level end record)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tactilecli.recording import read_recording

pytestmark = pytest.mark.slow

CLI = [sys.executable, "-m", "tactilecli.cli.main"]
ENV = {**os.environ, "COLUMNS": "80"}


def cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout, env=ENV)


def _capture_then(sig: signal.Signals, out: Path) -> tuple[int, str]:
    """Start a paper-length sim capture, send ``sig`` once a few MB are on disk, wait for exit."""
    # paced at 20x real time, the 222 s trial lasts at least 11 s however fast the machine is, so
    # the signal always falls inside it
    paced = out.parent / "paced.json"
    paced.write_text('{"pace": 20}')
    proc = subprocess.Popen([*CLI, "capture", "--object", "jar-01", "--seed", "5", "--preset", "paper",
                             "--driver-config", str(paced), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and not (out.exists() and out.stat().st_size > 2_500_000):
            if proc.poll() is not None:
                pytest.fail(f"capture ended before the signal: {proc.communicate()[1][-2000:]}")
            time.sleep(0.05)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, err


@pytest.fixture(scope="module")
def complete(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("done") / "done.mcap"
    res = cli("capture", "--object", "jar-01", "--eps", "swing", "--preset", "small", "--out", str(out))
    assert res.returncode == 0, res.stderr[-2000:]
    return out


def test_sigint_writes_an_interrupted_end_record_and_ingest_skips_it(complete: Path, tmp_path: Path) -> None:
    out = tmp_path / "cut.mcap"
    rc, err = _capture_then(signal.SIGINT, out)
    assert rc == 130, err[-2000:]
    assert "Traceback" not in err and "interrupted" in err
    rec = read_recording(out)
    assert rec.warnings == ()  # finalised, nothing to recover: only the end record tells
    doc = json.loads(cli("inspect", str(out), "--json").stdout)
    end = doc["trial_end"]
    assert end["status"] == "interrupted" and end["reason"].startswith("interrupted")
    assert int(end["procedures_done"]) < int(end["procedures_total"])
    assert abs(end["last_stamp_ns"] / 1e9 - doc["end_s"]) < 1e-6
    assert 0 < doc["duration_s"] < 222  # relative seconds, not seconds since 1970
    human = cli("inspect", str(out))
    assert human.returncode == 0
    assert "capture end: interrupted" in human.stderr
    assert max(len(line) for line in human.stderr.splitlines()) <= 80
    # ingest: a warning naming the file and the way out, and the trial is not in the dataset
    alone = cli("ingest", str(out), "--out", str(tmp_path / "none"))
    assert alone.returncode == 1 and "Traceback" not in alone.stderr
    assert "no recordings left to ingest: 1 interrupted or failed capture" in alone.stderr
    both = cli("ingest", str(complete), str(out), "--out", str(tmp_path / "ds"), "--json")
    assert both.returncode == 0, both.stderr[-2000:]
    summary = json.loads(both.stdout)
    assert summary["n_trials"] == 1 and summary["skipped"] == [{"path": str(out), "status": "interrupted"}]
    assert "warning: cut.mcap: capture interrupted" in both.stderr and "--include-interrupted" in both.stderr
    assert "1 interrupted skipped" in both.stderr
    more = cli("ingest", str(complete), str(out), "--out", str(tmp_path / "ds2"), "--include-interrupted", "--json")
    assert more.returncode == 0, more.stderr[-2000:]
    assert json.loads(more.stdout)["n_trials"] == 2 and "ingested (--include-interrupted)" in more.stderr


def test_sigterm_finalises_like_ctrl_c_and_says_so(tmp_path: Path) -> None:
    out = tmp_path / "term.mcap"
    rc, err = _capture_then(signal.SIGTERM, out)
    assert rc == 143, err[-2000:]
    assert "Traceback" not in err and "terminated" in err
    rec = read_recording(out)
    assert rec.warnings == ()
    end = rec.metadata["tactilecli.trial_end"]
    assert end["status"] == "interrupted" and end["reason"] == "interrupted (SIGTERM)"
    assert int(end["procedures_done"]) < int(end["procedures_total"])


def test_sigkill_leaves_no_end_record_and_inspect_says_so(tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    rc, _err = _capture_then(signal.SIGKILL, out)
    assert rc == -signal.SIGKILL
    doc = json.loads(cli("inspect", str(out), "--json").stdout)
    assert doc["complete"] is False and "tactilecli.trial_end" not in doc["metadata"]
    assert doc["trial_end"] == {"status": None, "note": "no end record: the capture did not finish"}
    human = cli("inspect", str(out)).stderr
    assert "no end record: the capture did not finish" in human and "cut short" in human


def test_complete_capture_starts_at_its_first_stamp(complete: Path) -> None:
    doc = json.loads(cli("inspect", str(complete), "--json").stdout)
    assert doc["trial_end"]["status"] == "complete"
    assert doc["start_s"] > 1.6e9 and 0 < doc["duration_s"] < 60  # the robot clock; a ~30 s trial
    topics = {t["topic"]: t for t in doc["topics"]}
    assert topics["/tactile/audio_info"]["first_s"] == doc["start_s"]
    assert topics["/tactile/ep_event"]["gaps"] is None  # sparse events: no gap statistics
    human = cli("inspect", str(complete)).stderr
    assert "capture end: complete" in human and max(len(x) for x in human.splitlines()) <= 80
    lines = human.splitlines()
    table = lines[lines.index(next(x for x in lines if x.startswith("topic"))) + 1:]
    table = table[:next(i for i, x in enumerate(table) if x.startswith("metadata"))]
    assert len(table) == len(doc["topics"])  # one line per topic
    assert all(x.split()[3] == "0.000" for x in table if not x.startswith("/tactile/ep_event"))  # from s: relative
