"""``tactilecli devices``: the audio input devices PortAudio sees (contact microphones)."""

from __future__ import annotations

from typing import Annotated

import typer

from tactilecli.cli._common import cli_command, console, emit_json

__all__ = ["register"]


@cli_command
def devices(
    as_json: Annotated[bool, typer.Option("--json", help="Print the device list as one JSON document.")] = False,
) -> None:
    """List audio input devices usable as --mic (index, name, channels, default rate)."""
    from tactilecli.drivers.audio_devices import list_input_devices

    found = list_input_devices()
    if as_json:
        emit_json({"kind": "devices", "inputs": found})
        return
    if not found:
        console.print(
            "no audio input devices: connect the microphones' audio interface "
            "(or use --mic wav:FILE for a dry run)"
        )
        return
    for d in found:
        mark = "*" if d.is_default else " "
        console.print(
            f"{mark} {d.index:3d}  {d.name}  [{d.hostapi}]  {d.max_input_channels} ch  "
            f"{d.default_samplerate:.0f} Hz"
        )


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    app.command("devices")(devices)
