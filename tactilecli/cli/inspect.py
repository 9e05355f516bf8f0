"""``tactilecli inspect FILE``: topics, types, counts, rates, duration, gaps and metadata."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from tactilecli.cli._common import cli_command, console, emit_json

__all__ = ["register"]


def _fmt(v: Any, spec: str = "") -> str:
    if v is None:
        return "-"
    return format(v, spec) if spec else str(v)


def _human(info: dict[str, Any]) -> None:
    size = info.get("size_bytes", 0) / 1e6
    state = "complete" if info.get("complete", True) else "[yellow]cut short[/]"
    console.print(
        f"[bold]{info['path']}[/]  {info['format']}  {size:.2f} MB  {info['message_count']} messages  "
        f"{info['duration_s']:.2f} s  {state}",
        soft_wrap=True,
    )
    if info.get("start_s") is not None:
        console.print(f"start {info['start_s']:.6f} s (times below are relative to it)")
    table = Table(show_edge=False, header_style="bold", pad_edge=False)
    table.add_column("topic", overflow="fold", ratio=3)
    table.add_column("type", overflow="fold", ratio=3)
    for col in ("count", "Hz", "from s", "to s", "gaps"):
        table.add_column(col, justify="right", no_wrap=True)
    t0 = info.get("start_s") or 0.0
    for t in info["topics"]:
        gaps = str(t["gaps"]) + (f" (max {t['max_gap_s']:.3f} s)" if t["gaps"] else "")
        table.add_row(
            t["topic"],
            t["type"],
            str(t["count"]),
            _fmt(t["rate_hz"], ".1f"),
            _fmt(None if t["first_s"] is None else t["first_s"] - t0, ".3f"),
            _fmt(None if t["last_s"] is None else t["last_s"] - t0, ".3f"),
            gaps,
        )
    console.print(table)
    for name, record in info.get("metadata", {}).items():
        console.print(f"[bold]metadata {name}[/]")
        for k, v in record.items():
            console.print(f"  {k}: {v}", markup=False, soft_wrap=True)
    for w in info.get("warnings", []):
        console.print(f"[yellow]warning:[/] {w}", soft_wrap=True)


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    @app.command("inspect")
    @cli_command
    def inspect_cmd(
        file: Annotated[Path, typer.Argument(help="An MCAP file, a ROS 1 .bag or a rosbag2 folder.")],
        json_out: Annotated[bool, typer.Option("--json", help="Print one JSON document on stdout.")] = False,
    ) -> None:
        """Show a recording's topics, types, message counts, rates, duration, gaps and metadata."""
        from tactilecli.recording import inspect_recording

        info = inspect_recording(file)
        if json_out:
            emit_json(info)
        else:
            _human(info)
