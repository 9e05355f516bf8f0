"""``tactilecli capture`` and ``tactilecli world catalogue|benchmark|listen``."""

from __future__ import annotations

import wave
from pathlib import Path
from typing import Annotated, Any

import typer

from tactilecli.cli._common import cli_command, console, emit_json, lazy_progress, progress_bar
from tactilecli.errors import ConfigError, RecordingError

__all__ = ["register"]


@cli_command
def capture_cmd(
    out: Annotated[Path, typer.Option("--out", "-o", help="Recording to write (.mcap).", dir_okay=False)],
    driver: Annotated[str, typer.Option("--driver", help="sim | franky")] = "sim",
    obj: Annotated[str | None, typer.Option("--object", help="Catalogue name (jar-01, jar-01:liquid-half) or "
                                            "key=value SPEC (radius=0.04,height=0.12,material=glass,...).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the EP randomisation and the world.")] = 0,
    eps: Annotated[str | None, typer.Option("--eps", help="Comma list of EPs (default: all six).")] = None,
    preset: Annotated[str, typer.Option("--preset", help="Transit timing: paper (~223 s) | small (~50 s).")] = "paper",
    robot: Annotated[str | None, typer.Option("--robot", help="Robot address (franky).")] = None,
    mic: Annotated[str | None, typer.Option("--mic", help="Microphone device SPEC (franky).")] = None,
    driver_config: Annotated[Path | None, typer.Option("--driver-config", exists=True, dir_okay=False,
                                                       help="Driver configuration (JSON/YAML).")] = None,
    decode: Annotated[Path | None, typer.Option("--decode", exists=True, file_okay=False,
                                                help="Representation run (train-rep --out): print the "
                                                     "property estimate live as windows arrive.")] = None,
    decode_every: Annotated[float, typer.Option("--decode-every", help="Seconds of recording between "
                                                "live estimates.")] = 5.0,
    strict_eps: Annotated[bool, typer.Option("--strict-eps", help="franky: refuse an EP whose drawn setting "
                                             "exceeds the limits (default: run its nearest feasible setting, "
                                             "docs/hardware.md).")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Run one exploration (the six EPs with transits) and write it as an MCAP recording."""
    from tactilecli.drivers.registry import DRIVERS, load_driver_config
    from tactilecli.drivers.schedule import PRESETS, make_schedule
    from tactilecli.drivers.trials import capture_trial
    from tactilecli.recording.topics import TOPICS
    from tactilecli.world.objects import parse_spec

    # every check before the announcement and the bar
    if driver not in DRIVERS:
        raise ConfigError(f"--driver {driver!r}: expected one of {', '.join(DRIVERS)}")
    if driver == "franky" and robot is None:
        raise ConfigError("--driver franky needs --robot HOST (the robot's address, e.g. 172.16.0.2)")
    if preset not in PRESETS:
        raise ConfigError(f"--preset {preset!r}: expected one of {', '.join(PRESETS)}")
    if out.suffix != ".mcap":
        raise ConfigError(f"--out {out}: expected a .mcap file name")
    if not out.parent.exists():
        raise ConfigError(f"--out {out}: folder {out.parent} does not exist")
    if obj is None and driver == "sim":
        raise ConfigError("--object: required with --driver sim (a catalogue name such as jar-01, or a SPEC; "
                          "see `tactilecli world catalogue`)")
    spec = parse_spec(obj) if obj is not None else None
    decoder = None
    if decode is not None:
        from tactilecli.evaluate.live import LiveDecoder

        decoder = LiveDecoder(decode, every_s=decode_every, emit=lambda line: console.print(line, markup=False))
    config = load_driver_config(driver_config)
    if strict_eps:
        config["strict_eps"] = True
    schedule = make_schedule(seed, eps=eps, options=preset)
    console.print(f"capturing {spec.object_id if spec else '(no object)'} with --driver {driver}: "
                  f"{len(schedule)} procedures, {schedule.duration_s:.1f} s")
    with progress_bar("capture", schedule.duration_s, disable=as_json) as advance:
        state: dict[str, Any] = {"n": 0, "ep": "transit"}
        ep_topic, wrench_topic = TOPICS["ep_event"][0], TOPICS["wrench"][0]

        def observe(topic: str, t_ns: int, payload: object) -> None:
            if topic == ep_topic and isinstance(payload, dict):
                state["ep"] = str(payload["ep"]) if payload.get("kind") == "begin" else "transit"
            elif topic == wrench_topic:  # 100 Hz: advance the bar once per second of trial
                state["n"] += 1
                if state["n"] % 100 == 0:
                    advance(1.0, status=state["ep"])

        path = capture_trial(spec, out, seed=seed, driver=driver, eps=eps, preset=preset,
                             robot_host=robot, mic=mic, config=config,
                             observers=(observe,) if decoder is None else (observe, decoder))
        advance(max(schedule.duration_s - int(state["n"]) // 100, 0.0), status="done")
    result: dict[str, Any] = {"path": str(path), "driver": driver, "object": spec.to_dict() if spec else None, "seed": seed,
              "eps": list(schedule.eps), "duration_s": round(schedule.duration_s, 3),
              "bytes": path.stat().st_size}
    if decoder is not None:
        import dataclasses

        decoder.finish()
        result["live_estimates"] = [dataclasses.asdict(e) for e in decoder.estimates]
    if as_json:
        emit_json(result)
    else:
        console.print(f"wrote {path} ({result['bytes'] / 1e6:.1f} MB, {result['duration_s']} s)")


@cli_command
def catalogue_cmd(
    as_json: Annotated[bool, typer.Option("--json", help="Print as JSON.")] = False,
    wide: Annotated[bool, typer.Option("--wide", help="Add the wall and contents substances (about 110 "
                                       "columns; the default fits 80).")] = False,
) -> None:
    """List the object pools: training containers and their configurations, Seen and Unseen sets.

    One object configuration per line: name, material, rigidity, radius and height [mm], total
    mass [g], and its trials per split of the paper preset.
    """
    from tactilecli.world.catalogue import axis_distribution, containers, plan_trials

    plans = plan_trials("paper")
    rows: dict[str, dict[str, Any]] = {}
    for p in plans:
        key = f"{p.obj.object_id}:{p.obj.content}-{p.obj.fill}"
        r = rows.setdefault(key, {"name": key, "object_id": p.obj.object_id, "content": p.obj.content,
                                  "fill": p.obj.fill, "material": p.obj.material, "rigidity": p.obj.rigidity,
                                  "substance": p.obj.substance, "content_substance": p.obj.content_substance,
                                  "radius_m": p.obj.radius_m, "height_m": p.obj.height_m,
                                  "total_mass_kg": round(p.obj.total_mass_kg, 4),
                                  "trials": {"train": 0, "seen": 0, "unseen": 0}})
        r["trials"][p.split] += 1
    doc = {"containers": {cid: c.to_dict() for cid, c in containers().items()}, "objects": list(rows.values()),
           "distribution": axis_distribution(plans)}
    if as_json:
        emit_json(doc)
        return
    name_w = max(len("name"), *(len(str(r["name"])) for r in rows.values()))
    extra = f" {'wall':<16} {'contents':<14}" if wide else ""
    console.print(f"{'name':<{name_w}} {'material':<8} {'rigidity':<10}{extra} {'R mm':>4} {'H mm':>4} {'g':>5} "
                  f"{'train':>5} {'seen':>4} {'unseen':>6}", style="bold", markup=False, highlight=False,
                  soft_wrap=True)
    for r in rows.values():
        t = r["trials"]
        extra = f" {str(r['substance']):<16} {str(r['content_substance']):<14}" if wide else ""
        console.print(
            f"{str(r['name']):<{name_w}} {str(r['material']):<8} {str(r['rigidity']):<10}{extra} "
            f"{float(r['radius_m']) * 1e3:>4.0f} {float(r['height_m']) * 1e3:>4.0f} "
            f"{float(r['total_mass_kg']) * 1e3:>5.0f} {t['train']:>5} {t['seen']:>4} {t['unseen']:>6}",
            markup=False, highlight=False, soft_wrap=True)
    n = {k: sum(int(r["trials"][k]) for r in rows.values()) for k in ("train", "seen", "unseen")}
    console.print(f"{len(rows)} configurations; trials (preset paper): train {n['train']}, seen {n['seen']}, "
                  f"unseen {n['unseen']}", markup=False, highlight=False, soft_wrap=True)


@cli_command
def benchmark_cmd(
    out: Annotated[Path, typer.Option("--out", "-o", help="Benchmark folder to write.", file_okay=False)],
    preset: Annotated[str, typer.Option("--preset", help="small (100 trials of ~50 s) | paper (190 of ~223 s)")]
    = "small",
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="Parallel processes.")] = 1,
    seed: Annotated[int, typer.Option("--seed", help="Benchmark seed.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Build the paper-shaped benchmark (train / seen / unseen recordings and benchmark.json)."""
    from tactilecli.scenes.benchmark import build_benchmark

    if preset not in ("small", "paper"):
        raise ConfigError(f"--preset {preset!r}: expected 'small' or 'paper'")
    with lazy_progress(f"benchmark ({preset})", as_json) as on_progress:  # opens with the library's total
        manifest = build_benchmark(out, preset=preset, jobs=jobs, seed=seed, on_progress=on_progress)
    import json

    doc = json.loads(manifest.read_text())
    if as_json:
        emit_json({"manifest": str(manifest), **doc})
    else:
        console.print(f"wrote {manifest} ({doc['n_trials']} trials)")


@cli_command
def listen_cmd(
    path: Annotated[Path, typer.Argument(help="Recording (.mcap, rosbag).", exists=True)],
    out: Annotated[Path, typer.Option("--out", "-o", help="WAV file to write.", dir_okay=False)],
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Write the microphone channels of a recording as a WAV file (16-bit, one channel per mic).

    Reads the audio topics only, so exploration recordings and demonstration episodes (which
    have no wrench topic) both work. The WAV is written atomically.
    """
    import dataclasses
    import os

    from tactilecli.recording import TOPICS, read_recording
    from tactilecli.recording.topicmap import BUILTIN_MAPS

    if not out.parent.is_dir():
        raise ConfigError(f"--out {out}: folder {out.parent} does not exist")
    audio_only = dataclasses.replace(BUILTIN_MAPS["tactilecli"], wrench=None, wrench_fallback=None, velocity=None,
                                     joints=None, ep_event=None)
    rec = read_recording(path, audio_only)
    if rec.audio is None or rec.audio.samples.size == 0:
        raise RecordingError(f"{path}: no audio messages; expected {TOPICS['audio'][0]} "
                             "(see `tactilecli inspect`)")
    a = rec.audio
    import numpy as np

    samples = np.ascontiguousarray(a.samples.astype("<i2"))
    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    try:
        with open(tmp, "wb") as fh, wave.open(fh, "wb") as w:
            w.setnchannels(int(a.channels))
            w.setsampwidth(2)
            w.setframerate(int(a.sample_rate))
            w.writeframes(samples.tobytes())
        os.replace(tmp, out)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ConfigError(f"--out {out}: cannot write ({exc.strerror or exc})") from exc
    result = {"path": str(out), "channels": int(a.channels), "sample_rate": int(a.sample_rate),
              "duration_s": round(samples.shape[0] / a.sample_rate, 3)}
    if as_json:
        emit_json(result)
    else:
        console.print(f"wrote {out} ({result['channels']} ch, {result['duration_s']} s)")


def register(app: typer.Typer, groups: dict[str, typer.Typer]) -> None:
    app.command("capture")(capture_cmd)
    world = groups["world"]
    world.command("catalogue")(catalogue_cmd)
    world.command("benchmark")(benchmark_cmd)
    world.command("listen")(listen_cmd)
