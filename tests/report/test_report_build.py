"""build_report and `tactilecli report` on hand-written inputs in the documented shapes."""

from __future__ import annotations

import base64
import csv
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from tactilecli.cli.main import app
from tactilecli.labels import AXES
from tactilecli.report import build_report, build_report_detailed
from tactilecli.report.paper_numbers import PAPER_LABEL
from tactilecli.report.tables import fmt_mean_std

from ._inputs_factory import write_experiment, write_run

runner = CliRunner()


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    root = tmp_path_factory.mktemp("inputs")
    runs = [write_run(root / "ours" / f"seed{s}", seed=s, rollouts=(s == 0)) for s in range(3)]
    ce = write_run(root / "ce", seed=11, base=0.75, decode=False)
    exp = write_experiment(root / "exp", suite="selection", variants=("mean_all", "attention", "ours"), seeds=(0, 1, 2))
    return [*runs, ce, exp]


@pytest.fixture(scope="module")
def html_report(inputs: list[Path], tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    return build_report_detailed(inputs, tmp_path_factory.mktemp("rep") / "report")


def _csv(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(path.read_text())))


def test_page_is_self_contained_and_every_image_is_a_png(html_report) -> None:  # type: ignore[no-untyped-def]
    text = html_report.index.read_text()
    assert "<script" not in text.lower()
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", text), "the page must not reach the network"
    srcs = re.findall(r'<img src="([^"]+)"', text)
    assert len(srcs) == len(html_report.figures) >= 8
    for src in srcs:
        assert src.startswith("data:image/png;base64,")
        img = Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1])))
        img.load()
        assert img.size[0] > 100 and img.size[1] > 100
        assert np.asarray(img.convert("L")).std() > 5, "a figure is blank"
    for p in html_report.figures:
        assert p.is_file() and p.parent.name == "figures"


def test_sections_present_and_missing_ones_listed(html_report) -> None:  # type: ignore[no-untyped-def]
    assert html_report.sections == ["accuracy", "confusion", "vocab", "stream", "policy", "training", "paper"]
    assert set(html_report.omitted) == {"Embedding space", "Token selection"}
    text = html_report.index.read_text()
    assert "Not in this report" in text and "RUN/embed/&lt;split&gt;.parquet" in text
    summary = json.loads((html_report.index.parent / "report.json").read_text())
    assert summary["kind"] == "report" and summary["sections"] == html_report.sections
    assert all((html_report.index.parent / f).is_file() for f in summary["figures"] + summary["tables"])


def test_runs_table_pools_seeds_with_sample_std(inputs: list[Path], html_report) -> None:  # type: ignore[no-untyped-def]
    rows = _csv(html_report.index.parent / "tables" / "runs-accuracy.csv")
    docs = [json.loads((r / "eval" / "seen.json").read_text()) for r in inputs[:3]]
    ours_s = next(r for r in rows if r["Method (split)"] == "ours (S)")
    for axis, col in zip(AXES, ("Content", "Fill Level", "Material", "Rigidity"), strict=True):
        vals = [d["accuracy"][axis] for d in docs]
        assert ours_s[col] == fmt_mean_std(float(np.mean(vals)), float(np.std(vals, ddof=1)))
    assert ours_s["source"] == "ours"
    # a single run has no std; the paper's rows are labelled and never mixed with ours
    ce_s = next(r for r in rows if r["Method (split)"] == "ce (S)")
    assert "±" not in ce_s["Content"]
    paper = [r for r in rows if r["source"] == PAPER_LABEL]
    assert any(r["Method (split)"] == "paper: CE baseline (real robot, S)" and r["Avg."] == "0.92 ± 0.02"
               for r in paper)
    assert all(r["Method (split)"].startswith("paper: ") for r in paper)


def test_experiment_table_in_paper_layout(inputs: list[Path], html_report) -> None:  # type: ignore[no-untyped-def]
    md = (html_report.index.parent / "tables" / "experiment-selection.md").read_text()
    assert "| Method (split) | Content | Fill Level | Material | Rigidity | Avg. |" in md
    exp = json.loads((inputs[-1] / "experiment.json").read_text())
    v = exp["variants"][0]["summary"]["unseen"]
    assert f"| {exp['variants'][0]['label']} (U) | {fmt_mean_std(v['content']['mean'], v['content']['std'])} |" in md
    # the paper's matching rows follow ours, in italics
    assert "*paper: mean pooling over all EPs (real robot, U)*" in md
    assert "*paper: attention over all EPs (real robot, S)*" in md


def test_policy_table_layout_and_paper_rows(html_report) -> None:  # type: ignore[no-untyped-def]
    md = (html_report.index.parent / "tables" / "policy-rearrange.md").read_text()
    lines = md.splitlines()
    assert lines[2] == "| Method | Strategy count | Strategy rate | Overall count | Overall rate |"
    assert "| **Seen objects** |" in md and "| **Unseen objects** |" in md
    assert md.index("Seen objects") < md.index("Unseen objects")
    assert "| none context (ours) | 22/54 | 0.41 | 17/54 | 0.31 |" in md
    assert "| *paper: text context, vision + tactile (real robot)* | *50/54* | *0.93* | *36/54* | *0.67* |" in md


def test_stream_and_vocab_tables(inputs: list[Path], html_report) -> None:  # type: ignore[no-untyped-def]
    rows = _csv(html_report.index.parent / "tables" / "stream.csv")
    first = next(r for r in rows if r["Variant (split)"] == "ours (seen)")
    vals = [json.loads((r / "stream" / "seen.json").read_text())["points"][0]["accuracy"]["mean"] for r in inputs[:3]]
    assert first["accuracy (mean ± std)"] == fmt_mean_std(float(np.mean(vals)), float(np.std(vals, ddof=1)))
    vocab = _csv(html_report.index.parent / "tables" / "vocab.csv")
    names = [r["Run / vocabulary"] for r in vocab]
    assert names[:3] == ["ours / training (from RUN/eval)", "ours / paraphrases", "ours / strict"]
    assert vocab[1][f"Unseen, {PAPER_LABEL}"] == "0.81"


def test_markdown_format_links_existing_figures(inputs: list[Path], tmp_path: Path) -> None:
    index = build_report([inputs[0], inputs[-1]], tmp_path / "md", fmt="md")
    assert index.name == "index.md"
    text = index.read_text()
    links = re.findall(r"!\[[^\]]*\]\((figures/[^)]+)\)", text)
    assert links and all((index.parent / link).is_file() for link in links)
    assert "| Method (split) | Content |" in text and not (index.parent / "index.html").exists()


def test_missing_inputs_omit_sections_and_rebuild_removes_stale_files(tmp_path: Path) -> None:
    run = write_run(tmp_path / "only-eval", stream=False, decode=False, metrics=False)
    out = tmp_path / "rep"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "stale.png").write_bytes(b"old")
    (out / "notes.txt").write_text("mine")
    result = build_report_detailed([run], out)
    assert result.sections == ["accuracy", "confusion", "paper"]
    assert {"Open-vocabulary decoding", "Accuracy vs exploration time", "Policy results", "Training"} <= set(result.omitted)
    assert not (out / "figures" / "stale.png").exists()
    assert (out / "notes.txt").read_text() == "mine", "only the report's own files are replaced"


def test_cli_json_and_human_output(inputs: list[Path], tmp_path: Path) -> None:
    result = runner.invoke(app, ["report", str(inputs[0]), "--out", str(tmp_path / "r"), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["format"] == "html" and Path(doc["index"]).is_file() and "accuracy" in doc["sections"]
    result = runner.invoke(app, ["report", str(inputs[0]), "--out", str(tmp_path / "r2"), "--format", "md"])
    assert result.exit_code == 0 and "report:" in result.output and "index.md" in result.output


def test_policy_experiment_counts_beside_the_paper(tmp_path: Path) -> None:
    from ._inputs_factory import write_policy_experiment

    exp = write_policy_experiment(tmp_path / "pexp")
    result = build_report_detailed([exp], tmp_path / "rep")
    assert result.sections == ["policy", "paper"]
    md = (tmp_path / "rep" / "tables" / "policy-rearrange-coffee.md").read_text()
    assert "| Text context, vision only (experiment, 2 seeds) | 24/30 | 0.80 | 22/30 | 0.73 |" in md
    # vibro=False selects the paper's "vision only" row, vibro=True the "vision + tactile" one
    assert "| *paper: text context, vision only (real robot)* | *41/45* | *0.91* | *40/45* | *0.89* |" in md
    assert "| *paper: text context, vision + tactile (real robot)* | *45/45* | *1.00* | *45/45* | *1.00* |" in md
    assert md.count("paper: ") == 3


def test_policy_counts_summed_over_tasks_beside_the_papers_sum(tmp_path: Path) -> None:
    from ._inputs_factory import write_policy_experiment

    coffee = write_policy_experiment(tmp_path / "coffee", seeds=(0, 1))  # 30 episodes per row
    pour = write_policy_experiment(tmp_path / "pour", task="pour", seeds=(0,))  # 15 per row
    doc = json.loads((pour / "experiment.json").read_text())
    doc["variants"] = [v for v in doc["variants"] if v["name"] != "text-vision-tactile"]
    (pour / "experiment.json").write_text(json.dumps(doc))
    build_report_detailed([coffee, pour], tmp_path / "rep")
    md = (tmp_path / "rep" / "tables" / "policy-all-tasks.md").read_text()
    # text, vision only: 24/30 and 22/30 (coffee) + 12/15 and 10/15 (pour)
    assert "| Text context, vision only (pour, rearrange-coffee) | 36/45 | 0.80 | 32/45 | 0.71 |" in md
    # the paper's text vision-only rows: coffee 41/45 and 40/45, pour 19/20 and 16/20
    assert ("| *paper: text context, vision only (real robot, pour, rearrange-coffee)* | *60/65* | *0.92* | *56/65* "
            "| *0.86* |") in md
    # no context: the paper has coffee 28/45, 25/45 and pour 10/20, 10/20
    assert "| *paper: baseline w/o context (real robot, pour, rearrange-coffee)* | *38/65* |" in md
    assert "vision + tactile" not in md  # run on one task only: in that task's table, not summed
    paper = (tmp_path / "rep" / "tables" / "paper-policy-all-tasks.md").read_text()
    assert ("| *Text context, vision + tactile (rearrange, rearrange-coffee, pour, open-box)* | *163/167* | *0.98* "
            "| *154/167* | *0.92* |") in paper
    assert "| *Text context, vision + tactile (rearrange, pour)* | *59/64* | *0.92* | *43/64* | *0.67* |" in paper
    # the same configurations trained with another setting: their own rows, never summed with the others
    tuned = write_policy_experiment(tmp_path / "tuned", seeds=(0,))
    doc = json.loads((tuned / "experiment.json").read_text())
    doc["settings"] = {"train.mel_dropout": 0.5, "train.lr": 0.001}  # as policy-experiment writes them
    (tuned / "experiment.json").write_text(json.dumps(doc))
    build_report_detailed([coffee, pour, tuned], tmp_path / "rep2")
    md = (tmp_path / "rep2" / "tables" / "policy-all-tasks.md").read_text()
    assert "| Text context, vision only (pour, rearrange-coffee) | 36/45 | 0.80 | 32/45 | 0.71 |" in md
    assert "mel_dropout" not in md  # run on rearrange-coffee only
    coffee_md = (tmp_path / "rep2" / "tables" / "policy-rearrange-coffee.md").read_text()
    assert ("| Text context, vision only (experiment, 1 seed; train.lr=0.001, train.mel_dropout=0.5) |"
            in coffee_md)
    assert "| Text context, vision only (experiment, 2 seeds) |" in coffee_md
    one = build_report_detailed([coffee], tmp_path / "rep1")
    assert one.sections == ["policy", "paper"]
    assert not (tmp_path / "rep1" / "tables" / "policy-all-tasks.md").exists()  # one task: nothing to sum


def test_experiments_on_two_representation_runs_get_two_row_labels(tmp_path: Path) -> None:
    from ._inputs_factory import write_policy_experiment

    made = []
    for name, sha in (("a", "3fa2c1d0" + "0" * 56), ("b", "9b1e77aa" + "1" * 56)):
        exp = write_policy_experiment(tmp_path / name, seeds=(0,))
        doc = json.loads((exp / "experiment.json").read_text())
        for v in doc["variants"]:  # as policy-experiment records the run a text context read
            if v["context"] == "text":
                v["representation"] = {"run": f"/runs/rep-{name}", "preset": "cpu", "seed": 0, "head": "triplet",
                                       "dataset": "ds", "weights_sha256": sha}
        (exp / "experiment.json").write_text(json.dumps(doc))
        made.append(exp)
    build_report_detailed(made, tmp_path / "rep")
    md = (tmp_path / "rep" / "tables" / "policy-rearrange-coffee.md").read_text()
    assert "| Text context, vision only (experiment, 1 seed; rep rep-a 3fa2c1d0) |" in md
    assert "| Text context, vision only (experiment, 1 seed; rep rep-b 9b1e77aa) |" in md
    assert md.count("| Baseline w/o context (experiment, 1 seed) |") == 2  # no representation: no tag
