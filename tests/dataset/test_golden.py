"""Ingest of the committed golden recordings equals the committed expected windows.

The expected windows were computed independently of the ingest code (librosa per window, the
analytic wrench/velocity signals, hand-written window arithmetic). To regenerate both the
recordings and the expectations after a deliberate change of definitions:

    .venv/bin/python fixtures/golden/regenerate.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tactilecli.dataset import ingest, open_dataset

GOLDEN = Path(__file__).resolve().parents[2] / "fixtures" / "golden"


@pytest.mark.parametrize("name", ["clean", "gappy"])
def test_golden_windows(name: str, tmp_path: Path) -> None:
    expected = np.load(GOLDEN / f"{name}.npz")
    summary = ingest([GOLDEN / f"{name}.mcap"], tmp_path / "ds")
    ds = open_dataset(tmp_path / "ds")
    n = expected["valid"].shape[0]
    assert len(ds) == n
    np.testing.assert_array_equal(ds.windows["valid"].to_numpy(), expected["valid"])
    assert list(ds.windows["ep"]) == list(expected["ep"])
    assert np.abs(ds.mel - expected["mel"]).max() < 1e-3
    valid = expected["valid"]
    np.testing.assert_allclose(ds.wrench[valid], expected["wrench"][valid], atol=1e-5)
    np.testing.assert_allclose(ds.velocity, expected["velocity"], atol=1e-6)
    t = ds.trials.iloc[0]
    assert (t.trial_id, t.content, t.rigidity) == (f"golden-{name}", "granular", "deformable")
    if name == "gappy":
        audio = summary["streams"]["audio"]
        assert (audio["gaps"], audio["duplicates"]) == (1, 1)
        assert summary["streams"]["wrench"]["gaps"] == 1
