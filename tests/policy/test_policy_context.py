from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tactilecli.errors import ModelError
from tactilecli.labels import AXES, AXIS_CLASSES
from tactilecli.policy.act.configuration import ContextKind
from tactilecli.policy.context import RepRun, make_provider, onehot, text_anchors
from tests.policy.conftest import OBJECTS, write_rep_run

LABELS = {k: OBJECTS[0][k] for k in AXES}


def test_onehot_layout() -> None:
    v = onehot(LABELS)
    assert v.shape == (12,) and v.sum() == 4
    assert v[AXIS_CLASSES["content"].index("liquid")] == 1
    with pytest.raises(ModelError, match="fill='brimming'"):
        onehot({**LABELS, "fill": "brimming"})


def test_text_anchors_are_minilm_prompt_means() -> None:
    a = text_anchors()
    assert set(a) == set(AXES)
    for axis in AXES:
        assert a[axis].shape == (len(AXIS_CLASSES[axis]), 384)
        np.testing.assert_allclose(np.linalg.norm(a[axis], axis=1), 1.0, rtol=1e-5)
    # different classes get different anchors
    assert np.linalg.norm(a["rigidity"][0] - a["rigidity"][1]) > 0.1


def test_oracle_and_text_context_is_the_mean_anchor(rep_run: Path) -> None:
    anchors = {ax: np.eye(len(AXIS_CLASSES[ax]), 4, dtype=np.float32) for ax in AXES}
    p = make_provider(ContextKind.oracle, None, anchors=anchors)
    v = p.training(LABELS, np.random.default_rng(0))
    expect = np.mean([anchors[ax][AXIS_CLASSES[ax].index(LABELS[ax])] for ax in AXES], axis=0)
    np.testing.assert_allclose(v, expect)
    vec, info = p.rollout(None, LABELS, eps=None)
    np.testing.assert_allclose(vec, expect)
    assert info["pred"] == LABELS
    text = make_provider(ContextKind.text, rep_run, anchors=anchors)
    np.testing.assert_allclose(text.training(LABELS, np.random.default_rng(0)), expect)


def test_tactile_context_samples_matching_embeddings(rep_run: Path) -> None:
    p = make_provider(ContextKind.tactile, rep_run)
    df = pd.read_parquet(rep_run / "embed" / "train.parquet")
    mine = np.stack(df.loc[df["content"] == "liquid", "embedding"].to_list())
    rng = np.random.default_rng(0)
    draws = np.stack([p.training(LABELS, rng) for _ in range(30)])
    assert p.dim == 16
    for d in draws:  # every draw is one of the matching trials' embeddings
        assert np.min(np.abs(mine - d).sum(1)) == 0
    assert len({tuple(d) for d in draws}) > 1  # and it varies
    assert p.missing_matches([LABELS]) == []
    odd = {**LABELS, "material": "glass"}
    assert p.missing_matches([odd]) == [tuple(odd[a] for a in AXES)]


def test_every_context_but_none_and_oracle_needs_a_rep() -> None:
    for kind in (ContextKind.tactile, ContextKind.no_position, ContextKind.text, ContextKind.onehot):
        with pytest.raises(ModelError, match=f"--context {kind.value}: needs --rep RUN"):
            make_provider(kind, None)
    assert make_provider(ContextKind.none, None).dim == 0


def test_bad_rep_runs(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="no config.json"):
        make_provider(ContextKind.tactile, tmp_path)
    (tmp_path / "config.json").write_text("{}")
    with pytest.raises(ModelError, match="no embeddings: run `tactilecli embed"):
        make_provider(ContextKind.tactile, tmp_path)
    (tmp_path / "embed").mkdir()
    pd.DataFrame({"trial_id": ["a"], "vector": [[1.0]]}).to_parquet(tmp_path / "embed" / "x.parquet")
    with pytest.raises(ModelError, match="no 'embedding' column"):
        make_provider(ContextKind.tactile, tmp_path)
    pd.DataFrame({"trial_id": ["a"], "embedding": [[1.0]]}).to_parquet(tmp_path / "embed" / "x.parquet")
    with pytest.raises(ModelError, match="has no labels"):
        make_provider(ContextKind.tactile, tmp_path)


def test_labels_as_a_map_column(tmp_path: Path) -> None:
    (tmp_path / "config.json").write_text("{}")
    (tmp_path / "embed").mkdir()
    pd.DataFrame({"trial_id": ["a"], "labels": [json.dumps(LABELS)], "embedding": [[1.0, 2.0]]}).to_parquet(
        tmp_path / "embed" / "x.parquet")
    p = make_provider(ContextKind.no_position, tmp_path)
    np.testing.assert_array_equal(p.training(LABELS, np.random.default_rng(0)), [1.0, 2.0])


def test_favoured_eps(tmp_path: Path, rep_run: Path) -> None:
    assert RepRun(rep_run).favoured_eps() == ["squeeze", "shake"]
    run = write_rep_run(tmp_path / "r")
    (run / "config.json").write_text("{}")
    assert RepRun(run).favoured_eps() is None
    df = pd.read_parquet(run / "embed" / "train.parquet")
    df["selected_eps"] = [["squeeze"] * 6 + ["swing"] * 3 + ["slide"]] * len(df)
    df.to_parquet(run / "embed" / "train.parquet")
    assert RepRun(run).favoured_eps() == ["squeeze", "swing", "slide"]
