"""``tactilecli inspect FILE``: topics, types, counts, rates, duration, gaps and metadata."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from tactilecli.cli._common import cli_command, console, emit_json

__all__ = ["register"]

#: Terminal width the default output fits; ``--wide`` prints long values whole.
WIDTH = 80


def _fmt(v: Any, spec: str = "") -> str:
    if v is None:
        return "-"
    return format(v, spec) if spec else str(v)


def _clip(text: str, room: int) -> str:
    if len(text) <= room:
        return text
    tail = f"... ({len(text)} chars, --wide)"
    return text[: max(room - len(tail), 8)] + tail


def _end_line(info: dict[str, Any]) -> str | None:
    end = info.get("trial_end")
    if end is None:
        return None
    if end.get("status") is None:
        return str(end["note"])
    parts = [f"capture end: {end['status']}"]
    if end.get("procedures_total"):
        parts.append(f"{end.get('procedures_done', '?')}/{end['procedures_total']} procedures")
    if end.get("last_stamp_ns") is not None and info.get("start_s") is not None:
        parts.append(f"last stamp {end['last_stamp_ns'] / 1e9 - info['start_s']:.3f} s")
    if end.get("stopped_in"):
        parts.append(f"stopped in {end['stopped_in']}")
    line = ", ".join(parts)
    if end.get("reason") and end["status"] != "complete":
        line += f" ({end['reason']})"
    return line


def _human(info: dict[str, Any], *, wide: bool = False) -> None:
    """One record per line; fits :data:`WIDTH` columns unless ``wide``."""

    def out(line: str, style: str | None = None) -> None:
        console.print(line if wide else _clip(line, WIDTH), markup=False, highlight=False, soft_wrap=True,
                      style=style)

    size = info.get("size_bytes", 0) / 1e6
    state = "complete" if info.get("complete", True) else "cut short"
    out(f"{info['path']}", "bold")
    out(f"{info['format']}  {size:.2f} MB  {info['message_count']} messages  {info['duration_s']:.2f} s  {state}")
    end = _end_line(info)
    if end is not None:
        status = (info.get("trial_end") or {}).get("status")
        out(end, None if status == "complete" else "yellow")
    if info.get("start_s") is not None:
        out(f"start {info['start_s']:.6f} s (times below are relative to it)")
    name_w = max([len("topic"), *(len(t["topic"]) for t in info["topics"])])
    if not wide:
        name_w = min(name_w, 30)
    head = f"{'topic':<{name_w}} {'count':>7} {'Hz':>6} {'from s':>8} {'to s':>8}  gaps"
    if wide:
        head += "  type"
    out(head, "bold")
    t0 = info.get("start_s") or 0.0
    for t in info["topics"]:
        if t["gaps"] is None:
            gaps = "-"
        else:
            gaps = str(t["gaps"]) + (f" (max {t['max_gap_s']:.3f} s)" if t["gaps"] else "")
        topic = t["topic"] if wide or len(t["topic"]) <= name_w else "..." + t["topic"][-(name_w - 3):]
        line = (
            f"{topic:<{name_w}} {t['count']:>7} {_fmt(t['rate_hz'], '.1f'):>6} "
            f"{_fmt(None if t['first_s'] is None else t['first_s'] - t0, '.3f'):>8} "
            f"{_fmt(None if t['last_s'] is None else t['last_s'] - t0, '.3f'):>8}  {gaps}"
        )
        if wide:
            line += f"  {t['type']}"
        out(line)
    for name, record in info.get("metadata", {}).items():
        out(f"metadata {name}", "bold")
        for k, v in record.items():
            head = f"  {k}: "
            out(head + (str(v) if wide else _clip(str(v), WIDTH - len(head))))
    for w in info.get("warnings", []):
        out(f"warning: {w}", "yellow")


@cli_command
def inspect_cmd(
    file: Annotated[Path, typer.Argument(help="An MCAP file, a ROS 1 .bag or a rosbag2 folder.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON document on stdout.")] = False,
    wide: Annotated[bool, typer.Option("--wide", help="Print long values (ep_schedule, types) whole "
                                       "instead of fitting 80 columns.")] = False,
) -> None:
    """Show a recording's topics, types, message counts, rates, duration, gaps and metadata."""
    from tactilecli.recording import inspect_recording

    info = inspect_recording(file)
    if json_out:
        emit_json(info)
    else:
        _human(info, wide=wide)


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    app.command("inspect")(inspect_cmd)
