"""``tactilecli export lerobot DATASET --out DIR`` and ``tactilecli import lerobot DIR --out DEMOSET``.

The LeRobot code (pyarrow, PyAV) is imported inside the commands, not when the CLI starts.
"""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path
from typing import Annotated

import typer

from tactilecli.cli._common import LazyBar, cli_command, console, emit_json
from tactilecli.errors import ConfigError

__all__ = ["register"]


def _cameras(specs: list[str] | None) -> dict[str, str] | None:
    if not specs:
        return None
    out: dict[str, str] = {}
    for spec in specs:
        role, sep, key = spec.partition("=")
        if not sep or role not in ("ext", "wrist") or not key:
            raise ConfigError(f"--camera {spec!r}: expected ext=FEATURE_KEY or wrist=FEATURE_KEY")
        out[role] = key
    if set(out) != {"ext", "wrist"}:
        raise ConfigError(f"--camera: got {sorted(out)}; expected both ext=KEY and wrist=KEY")
    return out


@cli_command
def export_lerobot_cmd(
    dataset: Annotated[Path, typer.Argument(help="A demonstration dataset (ingest-demos) or an exploration "
                                                 "dataset (ingest).", show_default=False)],
    out: Annotated[Path, typer.Option("--out", "-o", help="LeRobot v3 dataset folder to write.")],
    fps: Annotated[int | None, typer.Option("--fps", help="Frames per second: the dataset's rate (15 for "
                                            "demonstrations, 4 for explorations) or a divisor of it.")] = None,
    images: Annotated[bool, typer.Option("--images", help="Cameras as PNG image features instead of "
                                         "H.264 video.")] = False,
    crf: Annotated[int, typer.Option("--crf", help="Video quality (x264 CRF, lower is better).")] = 8,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON document.")] = False,
) -> None:
    """Export as a LeRobot v3 dataset (meta/, data/, videos/; see docs/lerobot.md)."""
    from tactilecli.export.lerobot import export_lerobot

    with ExitStack() as stack:
        summary = export_lerobot(dataset, out, fps=fps, images=images, crf=crf,
                                 on_progress=LazyBar(stack, "export", disable=json_out))
    console.print(f"exported {summary['kind']} {dataset}: {summary['n_episodes']} episodes, "
                  f"{summary['n_frames']} frames at {summary['fps']} fps into {out}", soft_wrap=True)
    if json_out:
        emit_json(summary)

@cli_command
def import_lerobot_cmd(
    root: Annotated[Path, typer.Argument(help="A LeRobot v3 dataset folder (meta/info.json).",
                                         show_default=False)],
    out: Annotated[Path, typer.Option("--out", "-o", help="Demonstration dataset folder to write.")],
    camera: Annotated[list[str] | None, typer.Option(
        "--camera", help="ext=KEY / wrist=KEY: which camera features are the external and wrist views "
        "(default observation.images.ext / observation.images.wrist).")] = None,
    state_key: Annotated[str, typer.Option("--state", help="State feature (8 values).")] = "observation.state",
    action_key: Annotated[str, typer.Option("--action", help="Action feature (8 values).")] = "action",
    no_tactile: Annotated[bool, typer.Option("--no-tactile", help="The dataset has no "
                                             "observation.tactile.mel: write zeros.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON document.")] = False,
) -> None:
    """Import a LeRobot v3 dataset as a demonstration dataset (for train-policy)."""
    from tactilecli.export.lerobot import import_lerobot

    with ExitStack() as stack:
        summary = import_lerobot(root, out, cameras=_cameras(camera), state_key=state_key, action_key=action_key,
                                 no_tactile=no_tactile, on_progress=LazyBar(stack, "import", disable=json_out))
    console.print(f"imported {root}: {summary['n_segments']} episodes, {summary['n_steps']} steps into {out}",
                  soft_wrap=True)
    if summary["filled_columns"]:
        console.print(f"[yellow]warning:[/] episode columns absent, filled with defaults: "
                      f"{', '.join(summary['filled_columns'])}", soft_wrap=True)
    if json_out:
        emit_json(summary)


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    export_app = typer.Typer(help="Write datasets in other ecosystems' formats.", no_args_is_help=True)
    import_app = typer.Typer(help="Read datasets from other ecosystems' formats.", no_args_is_help=True)
    app.add_typer(export_app, name="export")
    app.add_typer(import_app, name="import")
    export_app.command("lerobot")(export_lerobot_cmd)
    import_app.command("lerobot")(import_lerobot_cmd)
