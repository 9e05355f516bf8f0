"""The embedding figure and token selection: the embed table as `tactilecli.evaluate.embed` writes it,
anchors in the object space, UMAP with few points, a trial timeline from a real dataset store."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from PIL import Image

from tactilecli.labels import AXES, AXIS_CLASSES, EP_ORDER
from tactilecli.report import build_report_detailed
from tactilecli.report.embedding import _project, embedding_figure, read_anchors, read_embed_table, text_space_only
from tactilecli.report.tokens import ep_counts, parse_tokens, trial_timeline

from ._inputs_factory import DIM, write_json, write_run

_SELECTED = pa.list_(pa.struct([("rank", pa.int32()), ("window_index", pa.int64()), ("start_s", pa.float64()),
                                ("end_s", pa.float64()), ("modality", pa.string()), ("ep", pa.string()), ("score", pa.float32())]))


def _embed_like_evaluate(path: Path, n: int, dim: int, *, selected: bool = True) -> Path:
    """The schema of tactilecli.evaluate.embed: trial_id, split, axis columns, embedding, selected."""
    rng = np.random.default_rng(0)
    sel = [[{"rank": r, "window_index": w, "start_s": 0.25 * w, "end_s": 0.25 * w + 0.5, "modality": "vibro",
             "ep": EP_ORDER[w % 6].value, "score": 1.0 - 0.1 * r} for r, w in enumerate((1, 7, 14))] for _ in range(n)]
    table = pa.table({
        "trial_id": pa.array([f"t{i}" for i in range(n)], pa.string()),
        "split": pa.array(["seen"] * n, pa.string()),
        **{a: pa.array([AXIS_CLASSES[a][i % len(AXIS_CLASSES[a])] for i in range(n)], pa.string()) for a in AXES},
        "embedding": pa.array([rng.normal(size=dim).astype(np.float32) for _ in range(n)], pa.list_(pa.float32())),
        **({"selected": pa.array(sel, _SELECTED)} if selected else {}),
    })
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)
    return path


def test_reads_the_embed_table_of_evaluate(tmp_path: Path) -> None:
    t = read_embed_table(_embed_like_evaluate(tmp_path / "seen.parquet", 5, 12))
    assert t.trial_ids == [f"t{i}" for i in range(5)]
    assert t.labels["fill"] == ["empty", "half", "full", "empty", "half"]
    assert t.vectors["content"].shape == (5, 12)
    toks = parse_tokens(t.selected[0])
    assert [(k.window_index, k.ep, k.start_s) for k in toks] == [(1, "shake", 0.25), (7, "shake", 1.75), (14, "tap_table", 3.5)]
    assert ep_counts([parse_tokens(s) for s in t.selected], t.trial_ids) == {"shake": 10, "tap_table": 5}


@pytest.mark.parametrize("value", [[3, 5], np.array([3, 5]), '[3, 5]', '[{"window_index": 3}, {"window_index": 5}]'])
def test_token_cells_in_every_accepted_form(value) -> None:  # type: ignore[no-untyped-def]
    assert [t.window_index for t in parse_tokens(value)] == [3, 5]


def test_anchor_layouts(tmp_path: Path) -> None:
    from safetensors.numpy import save_file

    rng = np.random.default_rng(3)
    text = {f"text.{a}": rng.normal(size=(len(c), 384)).astype(np.float32) for a, c in AXIS_CLASSES.items()}
    obj = {f"object.{a}": rng.normal(size=(len(c), 32)).astype(np.float32) for a, c in AXIS_CLASSES.items()}
    save_file({**text, **obj}, str(tmp_path / "a.safetensors"))  # as train-rep writes them
    anchors = read_anchors(tmp_path / "a.safetensors")
    classes, vecs = anchors["material"]
    assert list(anchors) == list(AXES) and classes == ["plastic", "metal", "glass"] and vecs.shape == (3, 32)
    np.testing.assert_array_equal(vecs, obj["object.material"])  # what the run stored, not recomputed
    assert not text_space_only(tmp_path / "a.safetensors")
    # text-space anchors alone (a run from before train-rep stored object.<axis>) are not mapped
    save_file(text, str(tmp_path / "t.safetensors"))
    assert read_anchors(tmp_path / "t.safetensors") == {} and text_space_only(tmp_path / "t.safetensors")
    save_file({"rigidity/rigid": np.ones((2, 8), np.float32), "rigidity/deformable": np.zeros(8, np.float32)},
              str(tmp_path / "b.safetensors"))
    b = read_anchors(tmp_path / "b.safetensors")
    assert list(b) == ["rigidity"] and b["rigidity"][0] == ["rigid", "deformable"]
    (tmp_path / "c.safetensors").write_bytes(b"nope")
    from tactilecli.errors import ConfigError

    with pytest.raises(ConfigError, match="c.safetensors: not a safetensors file"):
        read_anchors(tmp_path / "c.safetensors")
    with pytest.raises(ConfigError, match="c.safetensors: not a safetensors file"):
        text_space_only(tmp_path / "c.safetensors")


def test_few_points_fall_back_to_pca_and_mismatched_anchors_are_noted(tmp_path: Path) -> None:
    xy, method = _project(np.random.default_rng(0).normal(size=(3, 8)), 0)
    assert xy.shape == (3, 2) and method.startswith("PCA")
    xy, _ = _project(np.ones((1, 8)), 0)
    assert xy.shape == (1, 2)
    t = read_embed_table(_embed_like_evaluate(tmp_path / "seen.parquet", 2, 8))
    anchors = {"content": (list(AXIS_CLASSES["content"]), np.eye(4, 6, dtype=np.float32))}
    png, notes = embedding_figure(t, anchors, tmp_path / "e.png", title="x")
    assert any("anchors have dimension 6, embeddings 8" in n for n in notes)
    assert Image.open(png).size[0] > 300


def _tiny_store(path: Path, trial_ids: list[str], n_win: int) -> Path:
    from tactilecli.dataset import write_store

    rows, trials = [], []
    for k, tid in enumerate(trial_ids):
        trials.append({"trial_id": tid, "split": "seen", "source": f"{tid}.mcap", "sha256": "0" * 64, "object_id": "o",
                       "content": "empty", "fill": "empty", "material": "metal", "rigidity": "rigid",
                       "duration_s": n_win * 0.25 + 0.25, "n_windows": n_win, "first_window": k * n_win})
        for w in range(n_win):
            ep = EP_ORDER[w // 4].value if w // 4 < 6 else "transit"
            rows.append({"trial_id": tid, "window_index": w, "start_s": 0.25 * w, "end_s": 0.25 * w + 0.5, "ep": ep,
                         "ep_index": w // 4 if w // 4 < 6 else -1, "valid": True})
    n = len(rows)
    rng = np.random.default_rng(0)
    stats = {"mel": {"mean": 0.0, "std": 1.0}, "wrench": {"mean": [0.0] * 6, "std": [1.0] * 6},
             "velocity": {"mean": [0.0] * 3, "std": [1.0] * 3}}
    return write_store(path, trials=pd.DataFrame(trials), windows=pd.DataFrame(rows),
                       arrays={"mel": rng.normal(size=(n, 1, 64, 69)).astype(np.float32),
                               "wrench": rng.normal(size=(n, 50, 6)).astype(np.float32),
                               "velocity": rng.normal(size=(n, 50, 3)).astype(np.float32)}, stats=stats)


def test_timeline_from_the_runs_dataset(tmp_path: Path) -> None:
    from tactilecli.dataset import open_dataset

    ds = open_dataset(_tiny_store(tmp_path / "ds", ["t0", "t1"], 24))
    segs, streams, picked, note = trial_timeline("t1", parse_tokens([2, 9, 21]), ds)
    assert "dataset" in note
    assert [s[0] for s in segs] == ["swing", "shake", "tap_table", "tap_cavity", "squeeze", "slide"]
    assert segs[0][1] == 0.0 and segs[1][1] == pytest.approx(1.0)
    assert picked == [(0.5, 1.0, "swing"), (2.25, 2.75, "tap_table"), (5.25, 5.75, "slide")]
    t, v = streams["|F| (N)"]
    assert len(t) == 24 * 25 and np.all(np.diff(t) > 0), "last hop of each window gives one continuous trace"
    assert ep_counts([parse_tokens([2, 9]), parse_tokens([21])], ["t0", "t1"], ds) == {"swing": 1, "tap_table": 1, "slide": 1}


def test_report_draws_timeline_with_dataset(tmp_path: Path) -> None:
    run = write_run(tmp_path / "run", stream=False, decode=False, metrics=False)
    _tiny_store(tmp_path / "ds", ["t0", "t1", "t2"], 24)
    write_json(run / "config.json", {"model": {"d_obj": DIM}, "data": {"dataset": str(tmp_path / "ds")}})
    _embed_like_evaluate(run / "embed" / "seen.parquet", 3, DIM)  # 3 trials: PCA layout, no UMAP JIT here
    res = build_report_detailed([run], tmp_path / "rep")
    assert "tokens" in res.sections and "embedding" in res.sections
    names = {f.name for f in res.figures}
    assert {"token-timeline.png", "token-eps-seen.png", "embedding-seen.png"} <= names
    page = res.index.read_text()
    assert "EP segments and streams from the run&#x27;s dataset" in page or "EP segments and streams from the run's dataset" in page
    assert "content: PCA (too few points for UMAP)" in " ".join(res.notes)
