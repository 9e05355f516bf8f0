"""A simulated capture cut at arbitrary bytes (a recorder killed mid-write) always reads back.

Regression: audio runs in the recovered buffer need not be in increasing order once the scan
places the tail of a cut file; the in-place compaction then corrupted the read
("memoryview assignment: lvalue and rvalue have different structures").
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from tactilecli.drivers.trials import capture_trial
from tactilecli.errors import TactileError
from tactilecli.recording import read_recording
from tactilecli.world.objects import parse_spec


@pytest.mark.slow
def test_capture_cut_anywhere_reads_back(tmp_path: Path) -> None:
    src = capture_trial(parse_spec("jar-01"), tmp_path / "full.mcap", seed=1, eps="swing", preset="small")
    data = src.read_bytes()
    full = read_recording(src)
    rng = random.Random(0)
    cut = tmp_path / "cut.mcap"
    recovered = 0
    for _ in range(60):
        n = rng.randrange(len(data) // 2, len(data))
        cut.write_bytes(data[:n])
        try:
            rec = read_recording(cut)
        except TactileError:
            continue  # a clear error is allowed (e.g. nothing complete); any other exception is not
        recovered += 1
        assert rec.audio is not None and full.audio is not None
        k = rec.audio.samples.shape[0]
        assert (rec.audio.samples == full.audio.samples[:k]).all()
    assert recovered >= 50
