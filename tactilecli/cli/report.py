"""``tactilecli report`` and ``tactilecli demo``."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from tactilecli.cli._common import cli_command, console, emit_json, lazy_progress

__all__ = ["register"]


class Format(str, Enum):
    html = "html"
    md = "md"


@cli_command
def report(
    inputs: Annotated[list[Path], typer.Argument(metavar="INPUT", help="Run folders, experiment folders or result files (JSON, embedding Parquet).", show_default=False)],
    out: Annotated[Path, typer.Option("--out", "-o", help="Report folder (index.html or index.md, figures/, tables/).")],
    fmt: Annotated[Format, typer.Option("--format", help="html: self-contained page; md: Markdown for docs/.")] = Format.html,
    json_out: Annotated[bool, typer.Option("--json", help="Print what was written as one JSON document.")] = False,
) -> None:
    """Tables and figures (the paper's layouts) from the JSON that runs and experiments wrote."""
    from tactilecli.report.builder import build_report_detailed

    with lazy_progress("report", json_out) as cb:  # opens once the inputs are read: a bad input is one line
        result = build_report_detailed(inputs, out, fmt=fmt.value, on_progress=cb)
    if json_out:
        emit_json({
            "index": result.index, "format": result.format, "sections": result.sections, "omitted": result.omitted,
            "figures": result.figures, "tables": result.tables, "notes": result.notes,
        })
        return
    console.print(f"sections: {', '.join(result.sections)}", soft_wrap=True)
    for title, why in result.omitted.items():  # one line each, never wrapped mid-field
        console.print(f"[yellow]omitted[/] {title}: {why}", soft_wrap=True)
    console.print(f"{len(result.figures)} figures, {len(result.tables)} table files")
    console.print(f"report: [bold]{result.index}[/]", soft_wrap=True)


@cli_command
def demo(
    out: Annotated[Path, typer.Option("--out", "-o", help="Demo folder: benchmark/, dataset/, run/, report/.")] = Path("out/demo"),
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="Worker processes for building and ingesting.")] = 1,
    json_out: Annotated[bool, typer.Option("--json", help="Print stages, accuracies and the report path as JSON.")] = False,
) -> None:
    """The whole pipeline on the small synthetic benchmark: build, ingest, train, evaluate, decode, report.

    A stage whose output is complete is skipped, so an interrupted demo resumes where it stopped.
    """
    from tactilecli.labels import AXES
    from tactilecli.pipeline import run_demo

    def on_stage(name: str, status: str, secs: float) -> None:
        console.print(f"[green]✓[/] {name:<9} {status} ({secs:.1f} s)" if status == "ran" else f"[dim]- {name:<9} skipped (complete)[/]")

    result = run_demo(out, jobs=jobs, stage_progress=lambda n: lazy_progress(n, json_out), on_stage=on_stage)
    if json_out:
        emit_json({"out": result.out, "report": result.report, "accuracy": result.accuracy,
                   "stages": result.stages, "total_s": round(result.total_s, 1)})
        return
    cols = [*AXES, "mean"]
    console.print("split   " + " ".join(f"{c:>9}" for c in cols))
    for split, acc in result.accuracy.items():
        console.print(f"{split:<7} " + " ".join(f"{acc[c]:>9.3f}" if c in acc else f"{'-':>9}" for c in cols))
    console.print(f"total {result.total_s / 60:.1f} min; report: [bold]{result.report}[/]", soft_wrap=True)


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    app.command("report")(report)
    app.command("demo")(demo)
