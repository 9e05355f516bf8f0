"""``tactilecli ingest INPUT... --out DATASET``: recordings -> windowed, featurised dataset store."""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path
from typing import Annotated, Any

import typer

from tactilecli.cli._common import cli_command, console, emit_json, progress_bar

__all__ = ["register"]

_MAX_WARNINGS_SHOWN = 20


class _Progress:
    """Adapts the library's ``on_progress(done, total, status)`` to a Rich bar, opened lazily."""

    def __init__(self, stack: ExitStack, *, disable: bool = False) -> None:
        self.stack = stack
        self.disable = disable
        self.advance: Any = None
        self.done: float = 0
        self.phase = ""

    def __call__(self, done: float, total: int | None, status: str) -> None:
        phase = "hashing" if status == "hashing" else "ingesting"
        if self.advance is None or (phase == "ingesting" and self.phase != "ingesting"):
            if status in ("hashing", "up to date"):
                return
            self.advance = self.stack.enter_context(progress_bar("ingest", total, disable=self.disable))
            self.phase, self.done = phase, 0
        self.advance(done - self.done, status=status)
        self.done = done


@cli_command
def ingest_cmd(
    inputs: Annotated[list[Path], typer.Argument(
        help="Recordings (.mcap, .bag, rosbag2 folders), folders to search, or benchmark folders.",
        show_default=False)],
    out: Annotated[Path, typer.Option("--out", "-o", help="Dataset folder to write.")],
    split: Annotated[str | None, typer.Option(
        "--split", help="Split name for trials whose recording names none (default train); for a benchmark "
        "folder, ingest only this split. A recording's own split (tactilecli.trial metadata) is kept; a "
        "--split that contradicts it is an error unless --force-split.")] = None,
    force_split: Annotated[bool, typer.Option(
        "--force-split", help="Let --split (or benchmark.json) override the split a recording names.")] = False,
    include_interrupted: Annotated[bool, typer.Option(
        "--include-interrupted", help="Also ingest captures whose end record says interrupted or failed "
        "(skipped with a warning by default).")] = False,
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="Recordings processed in parallel.")] = 1,
    topic_map: Annotated[str | None, typer.Option(
        "--topic-map", help="Built-in map (tactilecli, franka_ros2, franka_ros) or a YAML/TOML file.")] = None,
    window: Annotated[float, typer.Option("--window", help="Window length in seconds.")] = 0.5,
    hop: Annotated[float, typer.Option("--hop", help="Hop between windows in seconds.")] = 0.25,
    force: Annotated[bool, typer.Option("--force", help="Rebuild even if the dataset is up to date.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON document.")] = False,
) -> None:
    """Window, featurise and store recordings as a dataset (see docs/dataset.md)."""
    from tactilecli.dataset import ingest

    with ExitStack() as stack:
        summary = ingest(
            inputs, out, jobs=jobs, split=split, topic_map=topic_map, window_s=window, hop_s=hop,
            force=force, force_split=force_split, include_interrupted=include_interrupted,
            on_progress=_Progress(stack, disable=json_out),
        )
    warnings = summary.get("warnings", [])
    for line in warnings[:_MAX_WARNINGS_SHOWN]:
        console.print(f"[yellow]warning:[/] {line}", soft_wrap=True, markup=True, highlight=False)
    if len(warnings) > _MAX_WARNINGS_SHOWN:
        console.print(f"[yellow]... and {len(warnings) - _MAX_WARNINGS_SHOWN} more warnings in manifest.json[/]")
    splits = ", ".join(f"{k} {v}" for k, v in summary["splits"].items())
    skipped = f", {len(summary['skipped'])} interrupted skipped" if summary.get("skipped") else ""
    if summary["up_to_date"]:
        console.print(
            f"{summary['dataset']} is up to date ({summary['n_trials']} trials ({splits}){skipped}, "
            f"{summary['n_windows']} windows); nothing to do (--force rebuilds)", soft_wrap=True,
        )
    else:
        console.print(f"ingested {summary['n_trials']} trials ({splits}){skipped}", soft_wrap=True)
        console.print(
            f"{summary['n_windows']} windows ({summary['n_valid']} valid), {summary['n_mics']} mics at "
            f"{summary['sample_rate']} Hz, {summary['time_s']:.1f} s",
            soft_wrap=True,
        )
        console.print(f"into {summary['dataset']}", soft_wrap=True)
    n_default = summary.get("split_origins", {}).get("default", 0)
    if n_default:
        console.print(f"{n_default} trial{'s' if n_default != 1 else ''} without a recorded split went to "
                      f"'train' (the default; --split names another)", soft_wrap=True)
    if json_out:
        emit_json(summary)


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    app.command("ingest")(ingest_cmd)
