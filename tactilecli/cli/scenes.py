"""``tactilecli world demos`` and ``tactilecli ingest-demos``."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from tactilecli.cli._common import cli_command, console, emit_json, lazy_progress

__all__ = ["register"]


class ObjectSet(str, Enum):
    seen = "seen"
    unseen = "unseen"


@cli_command
def demos(
    task: Annotated[str, typer.Argument(help="rearrange | rearrange-coffee | pour | open-box")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for the episode .mcap files and demos.json.")],
    episodes: Annotated[int, typer.Option("--episodes", min=1, help="Number of expert episodes.")] = 10,
    objects: Annotated[ObjectSet, typer.Option("--objects", help="Object set the episodes draw from.")] = ObjectSet.seen,
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="Parallel worker processes.")] = 1,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the episode draws.")] = 0,
    image_size: Annotated[int, typer.Option("--image-size", min=16, max=512,
                                            help="Camera images are N x N pixels.")] = 96,
    cameras: Annotated[bool, typer.Option("--cameras/--no-cameras",
                                          help="Render the cameras (--no-cameras: black frames, for --obs state policies).")] = True,
    action_noise: Annotated[float, typer.Option(
        "--action-noise", help="Execute the expert's joint targets with Gaussian noise of this std [rad] and "
                               "record the clean targets (recovery data); 0: no noise.")] = 0.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the index as one JSON document.")] = False,
) -> None:
    """Record scripted-expert demonstrations of a task scene as MCAP files."""
    from tactilecli.scenes import record_demos

    with lazy_progress(f"demos {task}", as_json) as on_progress:  # drawn once the inputs are checked
        index = record_demos(task, out, episodes=episodes, objects=objects.value, jobs=jobs, seed=seed,
                             image_size=(image_size, image_size), render=cameras, action_noise_rad=action_noise,
                             on_progress=on_progress)
    console.print(f"{len(index['episodes'])} episodes in {out} (expert success {index['expert_success']:.0%})")
    if as_json:
        emit_json(index)


@cli_command
def ingest_demos_cmd(
    inputs: Annotated[list[Path], typer.Argument(help="Demonstration .mcap files or folders of them.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Demo dataset folder to write.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the manifest as one JSON document.")] = False,
) -> None:
    """Turn demonstration recordings into the policy's demonstration dataset."""
    from tactilecli.dataset.demos import ingest_demos

    with lazy_progress("ingest-demos", as_json) as on_progress:  # the bar opens with the real total
        manifest = ingest_demos(inputs, out, on_progress=on_progress)
    console.print(f"{manifest['n_segments']} segments, {manifest['n_steps']} steps -> {out}")
    if as_json:
        emit_json(manifest)


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    groups["world"].command("demos")(demos)
    app.command("ingest-demos")(ingest_demos_cmd)
