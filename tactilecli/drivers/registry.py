"""Driver registry: ``--driver sim|franky`` -> a (Robot, Microphone) pair.

The ``franky`` entry imports :mod:`tactilecli.drivers.franky` only when asked for (it pulls in
libfranka through franky-control); its factory is
``make_franky_driver(robot_host: str, mic: str, config: dict) -> (Robot, Microphone)``. The
config it receives is the ``--driver-config`` file's content plus ``object`` (the object spec
as a dict), ``seed`` and ``placement``, so a franky-sim capture can add the world's object.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tactilecli.drivers.base import Microphone, Robot
from tactilecli.errors import ConfigError
from tactilecli.world.catalogue import Placement
from tactilecli.world.objects import ObjectSpec

__all__ = ["DRIVERS", "DriverRequest", "load_driver_config", "make_driver"]


@dataclass(frozen=True)
class DriverRequest:
    """What a driver factory gets: the object (sim: simulated; franky: for world augmentation),
    seed, placement, robot address, microphone spec and the driver configuration."""

    obj: ObjectSpec | None
    seed: int = 0
    placement: Placement | None = None
    robot_host: str | None = None
    mic: str | None = None
    config: dict[str, Any] = field(default_factory=dict)


def _sim(req: DriverRequest) -> tuple[Robot, Microphone]:
    from tactilecli.drivers.sim import make_sim_driver

    if req.obj is None:
        raise ConfigError("--driver sim needs --object SPEC (a catalogue name or key=value geometry)")
    n_mics = req.config.get("n_mics", 2)
    if not isinstance(n_mics, int) or isinstance(n_mics, bool):
        raise ConfigError(f"--driver-config: n_mics={n_mics!r}; expected an integer 1..8")
    pace = req.config.get("pace")
    if pace is not None and (isinstance(pace, bool) or not isinstance(pace, (int, float)) or not pace > 0
                             or pace == float("inf")):
        raise ConfigError(f"--driver-config: pace={pace!r}; expected a positive number (times real time, "
                          "e.g. 1 for a live robot's pace)")
    unknown = sorted(set(req.config) - {"n_mics", "pace", "strict_eps"})
    if unknown:
        raise ConfigError(f"--driver-config: unknown key(s) {', '.join(unknown)} for --driver sim; "
                          "expected n_mics, pace")
    return make_sim_driver(req.obj, seed=req.seed, placement=req.placement, n_mics=n_mics,
                           pace=None if pace is None else float(pace))


def _franky(req: DriverRequest) -> tuple[Robot, Microphone]:
    if not req.robot_host:
        raise ConfigError("--driver franky needs --robot HOST (the robot's address, e.g. 172.16.0.2)")
    from tactilecli.drivers.franky import make_franky_driver

    config = dict(req.config)
    if req.obj is not None:
        config.setdefault("object", req.obj.to_dict())
    config.setdefault("seed", req.seed)
    if req.placement is not None:
        config.setdefault("placement", req.placement.to_dict())
    return make_franky_driver(req.robot_host, req.mic or "default", config)


DRIVERS: dict[str, Callable[[DriverRequest], tuple[Robot, Microphone]]] = {"sim": _sim, "franky": _franky}


def make_driver(name: str, request: DriverRequest) -> tuple[Robot, Microphone]:
    """The (robot, microphone) pair of driver ``name``."""
    if name not in DRIVERS:
        raise ConfigError(f"--driver {name!r}: expected one of {', '.join(DRIVERS)}")
    return DRIVERS[name](request)


def load_driver_config(path: str | Path | None) -> dict[str, Any]:
    """A driver configuration file (JSON, or YAML through safe_load) as a dict; None -> {}."""
    if path is None:
        return {}
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"--driver-config {p}: cannot read ({exc.strerror})") from exc
    try:
        data = json.loads(text) if p.suffix == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise ConfigError(f"--driver-config {p}: not valid {'JSON' if p.suffix == '.json' else 'YAML'} ({exc})") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"--driver-config {p}: top level is {type(data).__name__}; expected a mapping")
    return data
