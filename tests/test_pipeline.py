"""`tactilecli demo` orchestration (tactilecli.pipeline.run_demo): stage order, arguments, skipping
complete stages, resuming after a crash, and the printed result. The stage functions are replaced by
small stand-ins that write the documented files (the real chain runs in
tests/report/test_report_e2e.py)."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

import tactilecli.dataset
from tactilecli.cli.main import app
from tactilecli.errors import ConfigError, ModelError
from tactilecli.pipeline import run_demo
from tests.report._inputs_factory import write_embed, write_json, write_run

runner = CliRunner()


class Chain:
    """Stand-ins for the library entry points; records every call."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, dict[str, Any]]] = []
        self.crash_train = False

    def build_benchmark(self, out: Path, *, preset: str, jobs: int, on_progress: Any) -> Path:
        self.calls.append(("build_benchmark", {"preset": preset, "jobs": jobs}))
        on_progress(1, 2, "objects")
        write_json(out / "benchmark.json", {"format": "tactilecli-benchmark", "version": 1, "preset": preset,
                                            "splits": {"train": [], "seen": [], "unseen": []}})
        on_progress(2, 2, "done")
        return out

    def ingest(self, inputs: list[Path], out: Path, *, jobs: int, on_progress: Any) -> dict:
        self.calls.append(("ingest", {"inputs": inputs, "jobs": jobs}))
        write_json(out / "manifest.json", {"format": "tactilecli-dataset"})
        return {}

    def train_rep(self, dataset: Path, out: Path, *, preset: str, resume: bool, on_progress: Any) -> dict:
        self.calls.append(("train_rep", {"preset": preset, "resume": resume}))
        if (out / "config.json").is_file() and not resume:  # as train_rep: a run folder needs resume
            raise ModelError(f"{out}: already holds a run")
        write_json(out / "config.json", {"preset": preset})
        write_json(out / "checkpoints" / "last.json", {"epoch": 1})
        if self.crash_train:
            self.crash_train = False
            raise ModelError(f"{out}: out of patience")
        write_run(out, stream=False, decode=False)
        for f in (out / "eval").glob("*.json"):
            f.unlink()
        (out / "model.safetensors").write_bytes(b"weights")
        return {}

    def evaluate(self, run: Path, dataset: Path, *, split: str) -> dict:
        self.calls.append(("evaluate", {"split": split}))
        acc = {"content": 0.5, "fill": 0.75, "material": 1.0, "rigidity": 0.25, "mean": 0.625}
        doc = {"kind": "evaluation", "split": split, "n_trials": 4, "accuracy": acc}
        write_json(run / "eval" / f"{split}.json", doc)
        return doc

    def decode(self, run: Path, dataset: Path, *, split: str, vocab: str = "training", stream: bool = False) -> dict:
        self.calls.append(("decode", {"split": split, "vocab": vocab, "stream": stream}))
        acc = {"content": 0.5, "fill": 0.5, "material": 0.5, "rigidity": 0.5, "mean": 0.5}
        if stream:  # returned, not written: the demo writes it
            return {"kind": "stream", "split": split, "every_s": 15.0,
                    "points": [{"t_s": 15.0, "fraction": 0.5, "accuracy": acc}, {"t_s": 30.0, "fraction": 1.0, "accuracy": acc}]}
        doc = {"kind": "decode", "vocab": vocab, "split": split, "accuracy": acc, "trials": []}
        write_json(run / "decode" / f"{vocab}-{split}.json", doc)
        return doc

    def embed(self, run: Path, dataset: Path, *, split: str, out: Path) -> Path:
        self.calls.append(("embed", {"split": split}))
        import numpy as np

        return write_embed(out, 4, np.random.default_rng(0))


@pytest.fixture
def quick_report(monkeypatch: pytest.MonkeyPatch) -> list[list[Path]]:
    """build_report_detailed replaced by a stand-in (the real one runs in the first test): records its inputs."""
    import tactilecli.report.builder as builder

    seen: list[list[Path]] = []

    def fake(inputs: list[Path], out: Path, *, fmt: str = "html", on_progress: Any = None) -> builder.ReportResult:
        seen.append(list(inputs))
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "index.html").write_text("<html></html>")
        return builder.ReportResult(index=Path(out) / "index.html", format=fmt)

    monkeypatch.setattr(builder, "build_report_detailed", fake)
    return seen


@pytest.fixture
def chain(monkeypatch: pytest.MonkeyPatch) -> Chain:
    c = Chain()
    bench = types.ModuleType("tactilecli.scenes.benchmark")
    bench.build_benchmark = c.build_benchmark  # type: ignore[attr-defined]
    train = types.ModuleType("tactilecli.train")
    train.train_rep = c.train_rep  # type: ignore[attr-defined]
    evaluate = types.ModuleType("tactilecli.evaluate")
    evaluate.evaluate, evaluate.decode, evaluate.embed = c.evaluate, c.decode, c.embed  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "tactilecli.scenes.benchmark", bench)
    monkeypatch.setitem(sys.modules, "tactilecli.train", train)
    monkeypatch.setitem(sys.modules, "tactilecli.evaluate", evaluate)
    monkeypatch.setattr(tactilecli.dataset, "ingest", c.ingest, raising=False)
    return c


@pytest.mark.slow
def test_demo_runs_every_stage_in_order_then_skips_them(chain: Chain, tmp_path: Path) -> None:
    events: list[tuple[str, str]] = []
    res = run_demo(tmp_path / "demo", jobs=2, on_stage=lambda n, s, _: events.append((n, s)))
    assert [e for e in events] == [(n, "ran") for n in
                                  ("benchmark", "dataset", "train", "evaluate", "decode", "stream", "embed", "report")]
    names = [c[0] for c in chain.calls]
    assert names == ["build_benchmark", "ingest", "train_rep", "evaluate", "evaluate", "decode", "decode", "decode",
                     "decode", "decode", "decode", "embed", "embed"]
    assert chain.calls[0][1] == {"preset": "small", "jobs": 2}
    assert chain.calls[1][1] == {"inputs": [tmp_path / "demo" / "benchmark"], "jobs": 2}
    assert chain.calls[2][1] == {"preset": "cpu", "resume": False}
    assert [c[1] for c in chain.calls[5:11]] == [
        {"split": "seen", "vocab": "paraphrases", "stream": False}, {"split": "unseen", "vocab": "paraphrases", "stream": False},
        {"split": "seen", "vocab": "strict", "stream": False}, {"split": "unseen", "vocab": "strict", "stream": False},
        {"split": "seen", "vocab": "training", "stream": True}, {"split": "unseen", "vocab": "training", "stream": True}]
    run = tmp_path / "demo" / "run"
    assert json.loads((run / "stream" / "unseen.json").read_text())["kind"] == "stream"  # written by the demo
    assert res.accuracy["unseen"] == {"content": 0.5, "fill": 0.75, "material": 1.0, "rigidity": 0.25, "mean": 0.625}
    assert res.report == tmp_path / "demo" / "report" / "index.html" and res.report.is_file()
    page = res.report.read_text()
    assert "Open-vocabulary decoding" in page and "Accuracy vs exploration time" in page
    # a second demo finds every stage complete
    chain.calls.clear()
    events.clear()
    run_demo(tmp_path / "demo", on_stage=lambda n, s, _: events.append((n, s)))
    assert chain.calls == [] and [s for _, s in events] == ["skipped"] * 7 + ["ran"]


def test_demo_resumes_after_a_crash(chain: Chain, quick_report: list[list[Path]], tmp_path: Path) -> None:
    chain.crash_train = True
    with pytest.raises(ModelError, match="demo stage train: .*out of patience"):
        run_demo(tmp_path / "demo")
    chain.calls.clear()
    run_demo(tmp_path / "demo")
    assert [c[0] for c in chain.calls][:2] == ["train_rep", "evaluate"]
    assert chain.calls[0][1]["resume"] is True
    # a damaged result file is redone, the others are kept
    (tmp_path / "demo" / "run" / "eval" / "seen.json").write_text('{"kind": "evalu')
    chain.calls.clear()
    run_demo(tmp_path / "demo")
    assert [c for c in chain.calls] == [("evaluate", {"split": "seen"})]
    assert quick_report == [[tmp_path / "demo" / "run"]] * 2  # the crashed demo never reached it


def test_demo_cli_prints_accuracies_and_report(chain: Chain, quick_report: list[list[Path]], tmp_path: Path) -> None:
    res = runner.invoke(app, ["demo", "--out", str(tmp_path / "d"), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["accuracy"]["seen"]["mean"] == 0.625 and Path(doc["report"]).is_file()
    assert [s["stage"] for s in doc["stages"]][-1] == "report"
    res = runner.invoke(app, ["demo", "--out", str(tmp_path / "d")])
    assert res.exit_code == 0, res.output
    assert "unseen" in res.output and "0.625" in res.output and "index.html" in res.output
    (tmp_path / "f").write_text("x")
    res = runner.invoke(app, ["demo", "--out", str(tmp_path / "f")])
    assert res.exit_code == 1 and "exists and is not a folder" in res.output


def test_demo_names_a_missing_stage(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setitem(sys.modules, "tactilecli.scenes.benchmark", None)
    with pytest.raises(ConfigError, match=r"demo: needs tactilecli\.scenes\.benchmark\.build_benchmark"):
        run_demo(tmp_path / "demo")
    with pytest.raises(ConfigError, match="--jobs 0"):
        run_demo(tmp_path / "demo", jobs=0)
