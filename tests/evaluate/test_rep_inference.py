"""evaluate / decode / stream / EP subsets / embed on a real (tiny) trained run, and the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from tactilecli.cli.main import app
from tactilecli.errors import ConfigError, DatasetError, ModelError
from tactilecli.evaluate import decode, embed, evaluate
from tactilecli.labels import AXES
from tactilecli.train import train_rep
from tests.train.synth import make_dataset

runner = CliRunner()


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("inf")
    ds = make_dataset(root / "ds")
    train_rep(ds, root / "run", preset="tiny", overrides={"epochs": 2})
    return root / "run", ds


def test_evaluate_writes_contract_json(trained: tuple[Path, Path]) -> None:
    run, ds = trained
    doc = evaluate(run, ds, split="seen")
    on_disk = json.loads((run / "eval" / "seen.json").read_text())
    assert on_disk == doc
    assert doc["kind"] == "evaluation" and doc["split"] == "seen" and doc["n_trials"] == 6
    assert set(doc["accuracy"]) == {*AXES, "mean"}
    assert doc["accuracy"]["mean"] == pytest.approx(np.mean([doc["accuracy"][a] for a in AXES]))
    for a in AXES:
        m = np.asarray(doc["confusion"][a]["matrix"])
        assert m.sum() == 6 and m.shape == (len(doc["confusion"][a]["labels"]),) * 2
        assert np.trace(m) / 6 == pytest.approx(doc["accuracy"][a])
    # majority class of the training trials: rigid (4 of 6 configurations)
    assert doc["majority_baseline"]["rigidity"] == pytest.approx(4 / 6)


def test_decode_vocabularies(trained: tuple[Path, Path]) -> None:
    run, ds = trained
    for vocab in ("training", "paraphrases", "strict"):
        doc = decode(run, ds, split="unseen", vocab=vocab)
        assert (run / "decode" / f"{vocab}-unseen.json").is_file()
        assert doc["kind"] == "decode" and doc["vocab"] == vocab and len(doc["trials"]) == 6
        for t in doc["trials"]:
            for a in AXES:
                cell = t[a]
                assert set(cell) == {"true", "pred", "prompt", "margin"}
                assert cell["margin"] is None or cell["margin"] >= 0
    strict = decode(run, ds, split="unseen", vocab="strict")
    # strict has no prompt for solid content / full / glass: those trials are not scored
    assert strict["coverage"]["material"] == 5 and strict["coverage"]["rigidity"] == 6
    assert all(t["material"]["prompt"] in {"polymer", "steel"} for t in strict["trials"])


def test_decode_with_user_vocab_file(trained: tuple[Path, Path], tmp_path: Path) -> None:
    run, ds = trained
    f = tmp_path / "kitchen.yaml"
    f.write_text("base: training\nmode: replace\nprompts:\n  material:\n    metal: [tin can]\n")
    doc = decode(run, ds, split="seen", vocab=f)
    assert doc["vocab"] == "kitchen"
    assert {t["material"]["prompt"] for t in doc["trials"]} <= {"tin can", "plastic", "glass"}


def test_stream_and_ep_subsets(trained: tuple[Path, Path]) -> None:
    run, ds = trained
    doc = decode(run, ds, split="seen", stream=True, every_s=2.0)
    assert (run / "stream" / "seen.json").is_file()
    pts = doc["points"]
    assert [p["t_s"] for p in pts][:2] == [2.0, 4.0]
    assert pts[-1]["fraction"] == pytest.approx(1.0)
    assert all(0 < p["fraction"] <= 1 for p in pts)
    assert all(a["fraction"] < b["fraction"] for a, b in zip(pts, pts[1:]))
    # the last streaming point sees every window: it equals the offline decode
    full = decode(run, ds, split="seen", vocab="training")
    assert pts[-1]["accuracy"] == full["accuracy"]
    sub = decode(run, ds, split="seen", eps=["squeeze", "shake"])
    assert (run / "decode" / "training-seen-squeeze+shake.json").is_file()
    assert sub["eps"] == ["squeeze", "shake"]


def test_embed_parquet(trained: tuple[Path, Path], tmp_path: Path) -> None:
    run, ds = trained
    path = embed(run, ds, split="seen", out=tmp_path / "e.parquet")
    df = pd.read_parquet(path)
    assert list(df.columns) == ["trial_id", "split", *AXES, "embedding", "selected"]
    assert len(df) == 6
    emb = np.stack(df["embedding"].to_list())
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
    sel = df["selected"].iloc[0]
    assert len(sel) == 4  # K of the tiny preset
    scores = [s["score"] for s in sel]
    assert scores == sorted(scores, reverse=True)
    assert {s["modality"] for s in sel} <= {"vibro", "force", "velocity"}
    assert all(s["ep"] != "transit" for s in sel)
    assert embed(run, ds, split="seen") == run / "embed" / "seen.parquet"


def test_errors(trained: tuple[Path, Path], tmp_path: Path) -> None:
    run, ds = trained
    with pytest.raises(ModelError, match="no such run folder"):
        evaluate(tmp_path / "none", ds, split="seen")
    with pytest.raises(DatasetError, match="no split 'holdout'"):
        evaluate(run, ds, split="holdout")
    with pytest.raises(ConfigError, match="--eps"):
        decode(run, ds, split="seen", eps=["juggle"])
    with pytest.raises(ConfigError, match="--every"):
        decode(run, ds, split="seen", stream=True, every_s=0)
    with pytest.raises(ConfigError, match=r"\.parquet"):
        embed(run, ds, split="seen", out=tmp_path / "e.csv")
    half = tmp_path / "half"
    half.mkdir()
    (half / "checkpoints").mkdir()
    with pytest.raises(ModelError, match="--resume"):
        evaluate(half, ds, split="seen")
    broken = tmp_path / "broken"
    broken.mkdir()
    for name in ("config.json", "anchors.safetensors"):
        (broken / name).write_bytes((run / name).read_bytes())
    (broken / "model.safetensors").write_bytes(b"\x00" * 32)
    with pytest.raises(ModelError, match="not a readable safetensors"):
        evaluate(broken, ds, split="seen")
    one_mic = make_dataset(tmp_path / "mono", per_config={"seen": 1}, n_mics=1)
    with pytest.raises(DatasetError, match="microphone"):
        evaluate(run, one_mic, split="seen")


def test_cli_commands(trained: tuple[Path, Path], tmp_path: Path) -> None:
    run, ds = trained
    r = runner.invoke(app, ["evaluate", str(run), str(ds), "--split", "seen", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["kind"] == "evaluation" and "trials" not in doc
    r = runner.invoke(app, ["decode", str(run), str(ds), "--vocab", "paraphrases", "--split", "unseen", "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["vocab"] == "paraphrases"
    r = runner.invoke(app, ["decode", str(run), str(ds), "--stream", "--every", "3", "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["kind"] == "stream"
    r = runner.invoke(app, ["embed", str(run), str(ds), "--out", str(tmp_path / "x.parquet"), "--json"])
    assert r.exit_code == 0 and Path(json.loads(r.stdout)["path"]).is_file()
    r = runner.invoke(app, ["train-rep", str(ds), "--out", str(tmp_path / "cli-run"), "--preset", "tiny",
                            "--epochs", "1", "--modalities", "vibro,force", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["epochs"] == 1 and out["last"]["epoch"] == 1
    cfg = json.loads((tmp_path / "cli-run" / "config.json").read_text())
    assert cfg["model"]["modalities"] == ["vibro", "force"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["decode", "{run}", "{ds}", "--vocab", "nonsense"], "neither a built-in vocabulary"),
        (["decode", "{run}", "{ds}", "--eps", "swing,juggle"], "--eps"),
        (["evaluate", "{tmp}/missing", "{ds}"], "no such run folder"),
        (["evaluate", "{run}", "{tmp}/missing"], "no such dataset folder"),
        (["train-rep", "{ds}", "--out", "{run}", "--preset", "tiny"], "already holds a run"),
        (["train-rep", "{ds}", "--out", "{tmp}/r", "--preset", "tiny", "--modalities", "sound"], "model.modalities"),
        (["train-rep", "{ds}", "--out", "{tmp}/r", "--preset", "tiny", "--selection", "max"], "model.selection"),
        (["experiment", "full", "{ds}", "--out", "{tmp}/e", "--seeds", "3-1"], "--seeds '3-1'"),
        (["experiment", "all", "{ds}", "--out", "{tmp}/e", "--seeds", "x"], "--seeds 'x'"),
        (["experiment", "full", "{ds}", "--out", "{tmp}/e", "--preset", "tiny", "--set", "model.kk=3"],
         "override 'model.kk': unknown model field"),
        (["experiment", "full", "{ds}", "--out", "{tmp}/e", "--set", "epochs"], "--set 'epochs': expected section.field=value"),
    ],
)
def test_cli_errors(trained: tuple[Path, Path], tmp_path: Path, args: list[str], message: str) -> None:
    run, ds = trained
    argv = [a.format(run=run, ds=ds, tmp=tmp_path) for a in args]
    r = runner.invoke(app, argv)
    assert r.exit_code == 1, r.output
    assert "error:" in r.output and message in r.output
    assert "Traceback" not in r.output
