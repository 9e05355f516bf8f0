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

    def __init__(self, stack: ExitStack) -> None:
        self.stack = stack
        self.advance: Any = None
        self.done = 0
        self.phase = ""

    def __call__(self, done: int, total: int | None, status: str) -> None:
        phase = "hashing" if status == "hashing" else "ingesting"
        if self.advance is None or (phase == "ingesting" and self.phase != "ingesting"):
            if status in ("hashing", "up to date"):
                return
            self.advance = self.stack.enter_context(progress_bar("ingest", total))
            self.phase, self.done = phase, 0
        self.advance(done - self.done, status=status)
        self.done = done


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    @app.command("ingest")
    @cli_command
    def ingest_cmd(
        inputs: Annotated[list[Path], typer.Argument(
            help="Recordings (.mcap, .bag, rosbag2 folders), folders to search, or benchmark folders.",
            show_default=False)],
        out: Annotated[Path, typer.Option("--out", "-o", help="Dataset folder to write.")],
        split: Annotated[str | None, typer.Option(
            "--split", help="Split name for the trials (default train); for a benchmark folder, ingest only "
            "this split.")] = None,
        jobs: Annotated[int, typer.Option("--jobs", "-j", help="Recordings processed in parallel.")] = 1,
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
                force=force, on_progress=_Progress(stack),
            )
        warnings = summary.get("warnings", [])
        for line in warnings[:_MAX_WARNINGS_SHOWN]:
            console.print(f"[yellow]warning:[/] {line}", soft_wrap=True, markup=True, highlight=False)
        if len(warnings) > _MAX_WARNINGS_SHOWN:
            console.print(f"[yellow]... and {len(warnings) - _MAX_WARNINGS_SHOWN} more warnings in manifest.json[/]")
        splits = ", ".join(f"{k} {v}" for k, v in summary["splits"].items())
        if summary["up_to_date"]:
            console.print(
                f"{summary['dataset']} is up to date ({summary['n_trials']} trials, {summary['n_windows']} windows); "
                "nothing to do (--force rebuilds)", soft_wrap=True,
            )
        else:
            console.print(
                f"ingested {summary['n_trials']} trials ({splits}), {summary['n_windows']} windows "
                f"({summary['n_valid']} valid), {summary['n_mics']} mics at {summary['sample_rate']} Hz "
                f"into {summary['dataset']} in {summary['time_s']:.1f} s", soft_wrap=True,
            )
        if json_out:
            emit_json(summary)
