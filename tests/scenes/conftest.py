"""Shared helpers for the scene tests: fixed single-object placements keep episodes short."""

from __future__ import annotations

import numpy as np
import pytest

from tactilecli.scenes.tasks import object_pool


def pick(task: str, objects: str, **want: str):
    """The first pool object of ``task`` whose hidden properties match ``want``."""
    for spec in object_pool(task, objects):
        if all(getattr(spec, k) == v for k, v in want.items()):
            return spec
    raise LookupError(f"no {task}/{objects} object with {want}")


def placed(spec, xy=(0.52, -0.05), yaw=0.3):
    return (spec, np.array([xy[0], xy[1], spec.height_m / 2 + 0.001]), yaw)


@pytest.fixture
def rigid_liquid():
    return pick("rearrange", "seen", rigidity="rigid", content="liquid")


@pytest.fixture
def deformable_filled():
    for spec in object_pool("rearrange", "seen"):
        if spec.rigidity == "deformable" and spec.content != "empty":
            return spec
    raise LookupError("no deformable filled object")
