"""End to end on a real tiny run: train_rep (tiny preset) on a small learnable store, evaluate,
decode (paraphrases, strict, streaming), embed, then `tactilecli report` in a subprocess."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tactilecli.report.tables import fmt_mean_std


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    from tactilecli.evaluate import decode, embed, evaluate
    from tactilecli.train import train_rep
    from tests.train.synth import make_dataset

    root = tmp_path_factory.mktemp("e2e")
    ds = make_dataset(root / "dataset", per_config={"train": 3, "seen": 1, "unseen": 1}, windows_per_ep=2, n_mics=1)
    run = root / "run"
    train_rep(ds, run, preset="tiny", seed=0)
    for split in ("seen", "unseen"):
        evaluate(run, ds, split=split)
        for vocab in ("paraphrases", "strict"):
            decode(run, ds, split=split, vocab=vocab)
        decode(run, ds, split=split, stream=True, every_s=2.0)
        embed(run, ds, split=split)
    return run, ds


@pytest.mark.slow
def test_report_of_a_real_run(tiny_run: tuple[Path, Path], tmp_path: Path) -> None:
    run, _ = tiny_run
    out = tmp_path / "report"
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    proc = subprocess.run([sys.executable, "-m", "tactilecli.cli.main", "report", str(run), "--out", str(out), "--json"],
                          capture_output=True, text=True, timeout=600, env=env, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    doc = json.loads(proc.stdout)
    assert doc["sections"] == ["accuracy", "confusion", "vocab", "stream", "embedding", "tokens", "training", "paper"]
    assert list(doc["omitted"]) == ["Policy results"]
    # the table shows exactly what evaluate wrote
    ev = json.loads((run / "eval" / "unseen.json").read_text())
    rows = list(csv.DictReader(io.StringIO((out / "tables" / "runs-accuracy.csv").read_text())))
    preset = json.loads((run / "config.json").read_text())["preset"]
    row = next(r for r in rows if r["Method (split)"] == f"{preset} preset (U)")  # our runs named by their preset
    assert row["Material"] == fmt_mean_std(ev["accuracy"]["material"]) and row["Avg."] == fmt_mean_std(ev["accuracy"]["mean"])
    training = next(csv.DictReader(io.StringIO((out / "tables" / "training.csv").read_text())))
    cfg = json.loads((run / "config.json").read_text())
    assert training["Model"].startswith(f"{cfg['preset']}; vibro (cnn) + force + velocity; topk K=")
    figures = {Path(f).name for f in doc["figures"]}
    assert {"token-timeline.png", "token-eps-seen.png", "embedding-seen.png", "stream.png", "vocab-run.png"} <= figures
    page = (out / "index.html").read_text()
    assert "EP segments and streams from the run" in page, "the timeline is drawn from the run's dataset"
    vocab = list(csv.DictReader(io.StringIO((out / "tables" / "vocab.csv").read_text())))
    assert [r["Run / vocabulary"] for r in vocab] == ["run / training (from RUN/eval)", "run / paraphrases", "run / strict"]
    # 6 trials + anchors: fewer points than UMAP's default 15 neighbours, still a UMAP layout (no PCA fallback)
    assert not any("PCA" in n for n in doc["notes"])


@pytest.mark.slow
def test_the_report_draws_the_anchors_the_run_stored(tiny_run: tuple[Path, Path], tmp_path: Path) -> None:
    """train-rep stores its anchors in the object space (object.<axis>, beside the 384-d text.<axis>);
    the report draws those without importing the model, and omits the figure for an older run whose
    anchors.safetensors holds the text-space anchors only."""
    import numpy as np
    from safetensors.numpy import load_file, save_file

    from tactilecli.labels import AXES, AXIS_CLASSES
    from tactilecli.report import build_report_detailed
    from tactilecli.train import load_run

    run, _ = tiny_run
    stored = load_file(str(run / "anchors.safetensors"))
    loaded = load_run(run)
    d_obj = loaded.config["model"]["d_obj"]
    for axis in AXES:
        assert stored[f"object.{axis}"].shape == (len(AXIS_CLASSES[axis]), d_obj)
        assert stored[f"text.{axis}"].shape == (len(AXIS_CLASSES[axis]), 384)
        np.testing.assert_allclose(stored[f"object.{axis}"], loaded.anchors[axis].numpy(), rtol=1e-6, atol=1e-6)

    code = ("import json, sys; from pathlib import Path; from tactilecli.report import build_report_detailed; "
            "r = build_report_detailed([Path(sys.argv[1])], Path(sys.argv[2])); "
            "print(json.dumps({'sections': r.sections, 'notes': r.notes, 'figures': [str(f) for f in r.figures], "
            "'models': sorted(m for m in sys.modules if m.startswith(('tactilecli.models', 'tactilecli.train')))}))")
    proc = subprocess.run([sys.executable, "-c", code, str(run), str(tmp_path / "report")], capture_output=True,
                          text=True, timeout=600, env={**os.environ, "HF_HUB_OFFLINE": "1"}, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "embedding" in doc["sections"] and any(Path(f).name == "embedding-seen.png" for f in doc["figures"])
    assert not any("anchors" in n for n in doc["notes"]), doc["notes"]  # drawn, no dimension mismatch
    assert doc["models"] == [], "the report imported the model to draw the anchors"

    old = tmp_path / "old-run"
    shutil.copytree(run, old)
    save_file({k: v for k, v in stored.items() if k.startswith("text.")}, str(old / "anchors.safetensors"))
    res = build_report_detailed([old], tmp_path / "old-report")
    assert "embedding" not in res.sections and "tokens" in res.sections
    assert "text-space anchors only" in res.omitted["Embedding space"]
    assert not (tmp_path / "old-report" / "figures" / "embedding-seen.png").exists()


def test_bad_run_file_fails_in_a_subprocess(tmp_path: Path) -> None:
    from ._inputs_factory import write_run

    run = write_run(tmp_path / "good")
    bad = tmp_path / "run"
    (bad / "eval").mkdir(parents=True)
    doc = json.loads((run / "eval" / "seen.json").read_text())
    doc["accuracy"]["fill"] = "high"
    (bad / "eval" / "seen.json").write_text(json.dumps(doc))
    proc = subprocess.run([sys.executable, "-m", "tactilecli.cli.main", "report", str(bad), "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 1
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "seen.json: $.accuracy.fill: 'high' is not of type 'number', 'null'" in lines[0]
