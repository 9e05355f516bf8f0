"""The one Normalizer: the representation's dataset statistics (mean/std) and its files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tactilecli.errors import DatasetError
from tactilecli.features.normalizer import Normalizer

STATS = {"mel": {"mean": -42.5, "std": 11.0}, "wrench": {"mean": [0.5] * 6, "std": [2.0, 0.0, 1.0, 1.0, 1.0, 1.0]},
         "velocity": {"mean": [0.0] * 3, "std": [0.1] * 3}, "count": {"mel": 10}, "split": "train"}


def test_from_stats_standardizes_and_floors_a_constant_channel() -> None:
    norm = Normalizer.from_stats(STATS)
    assert isinstance(norm.mean["mel"], float) and norm.std["wrench"][1] == 1.0
    w = np.ones((4, 50, 6), np.float32)
    z = norm.standardize("wrench", w)
    assert z.dtype == np.float32
    np.testing.assert_allclose(z[0, 0], [0.25, 0.5, 0.5, 0.5, 0.5, 0.5])
    mel = np.full((2, 2, 4, 3), -31.5, np.float32)
    out = norm.standardize("mel", mel)
    assert out.dtype == np.float32 and np.allclose(out, 1.0)


def test_to_dict_is_the_stats_layout_and_reads_back() -> None:
    norm = Normalizer.from_stats(STATS)
    doc = json.loads(json.dumps(norm.to_dict()))
    assert list(doc) == ["mel", "wrench", "velocity"]
    assert doc["mel"] == {"mean": -42.5, "std": 11.0} and doc["wrench"]["std"][1] == 1.0
    again = Normalizer.from_stats(doc)  # a run's data.stats is read as a dataset's stats.json
    assert again.to_dict() == doc and Normalizer.from_dict(doc, source="x").to_dict() == doc


def test_bad_stats_are_one_line() -> None:
    with pytest.raises(DatasetError, match="stats.json: expected mel"):
        Normalizer.from_stats({"mel": {"mean": 0.0, "std": 1.0}, "wrench": {"mean": [0.0] * 5, "std": [1.0] * 5}})
