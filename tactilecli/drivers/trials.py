"""One exploration trial end to end: object + placement + seed -> schedule -> driver -> recording."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from tactilecli.drivers.registry import DriverRequest, make_driver
from tactilecli.drivers.schedule import ScheduleOptions, make_schedule
from tactilecli.drivers.session import Observer, capture
from tactilecli.world.catalogue import Placement, TrialPlan
from tactilecli.world.objects import ObjectSpec

__all__ = ["capture_trial", "capture_plan"]


def capture_trial(obj: ObjectSpec | None, out: str | Path, *, seed: int = 0, driver: str = "sim",
                  eps: str | Iterable[str] | None = None, preset: str | ScheduleOptions = "paper",
                  placement: Placement | None = None, trial_id: str | None = None, split: str | None = None,
                  robot_host: str | None = None, mic: str | None = None, config: dict[str, Any] | None = None,
                  observers: Iterable[Observer] = ()) -> Path:
    """Capture one trial of ``obj`` with ``driver`` into ``out``; returns ``out``."""
    pl = placement or Placement("default", 0.5, 0.0, 0.025, 0.3)
    schedule = make_schedule(seed, eps=eps, options=preset)
    robot, microphone = make_driver(driver, DriverRequest(obj, seed, pl, robot_host, mic, dict(config or {})))
    if obj is not None:
        tid = trial_id or f"{obj.object_id}-{obj.content}-{obj.fill}-s{seed}"
    else:  # a real object whose properties the user did not state: no labels are recorded
        tid = trial_id or f"{Path(out).stem}-s{seed}"
    trial = {"trial_id": tid, "driver": driver, "seed": str(seed), "placement": json.dumps(pl.to_dict(),
                                                                                          sort_keys=True)}
    if split:
        trial["split"] = split
    metadata: dict[str, dict[str, str]] = {"tactilecli.trial": trial}
    if obj is not None:
        metadata["tactilecli.object"] = obj.metadata()
    return capture(robot, microphone, schedule, out, metadata=metadata, observers=observers)


def capture_plan(plan: TrialPlan, out: str | Path, *, preset: str = "paper") -> Path:
    """Capture one benchmark trial (simulated)."""
    return capture_trial(plan.obj, out, seed=plan.seed, preset=preset, placement=plan.placement,
                         trial_id=plan.trial_id, split=plan.split)
