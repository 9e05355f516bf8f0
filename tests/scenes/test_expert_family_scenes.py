"""One IK posture family per strategy: nearby placements get nearby pre-grasp postures.

The check of issue 13: no pair of placements less than 2 cm apart whose pre-grasp joint vectors
differ by more than 0.2 rad (a policy cannot average two postures). Placements are moved in one
scene (the object's free joint), along lines 1.5 cm apart across the pour spawn area.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tactilecli.scenes.expert import Expert
from tactilecli.scenes.sim import SceneSim

from .conftest import pick


def _placements() -> np.ndarray:
    ys = np.arange(-0.15, 0.10 + 1e-9, 0.015)
    xs = np.arange(0.45, 0.60 + 1e-9, 0.015)
    rows = [(x, y) for x in (0.45, 0.525, 0.60) for y in ys] + [(x, y) for y in (-0.15, -0.02, 0.10) for x in xs]
    return np.unique(np.round(np.array(rows), 4), axis=0)


def _pregrasp_postures(content: str, grasp: str) -> tuple[np.ndarray, np.ndarray]:
    spec = pick("pour", "seen", content=content)
    sim = SceneSim([(spec, np.array([0.5, 0.0, spec.height_m / 2 + 0.001]), 0.0)], furniture=("bin", "sink"))
    adr = sim.model.jnt_qposadr[sim.model.body_jntadr[sim.bodies[0]]]
    pts = _placements()
    qs = []
    for x, y in pts:
        sim.data.qpos[adr:adr + 3] = [x, y, spec.height_m / 2 + 0.001]
        mujoco.mj_forward(sim.model, sim.data)
        qs.append(Expert(sim).pregrasp(0, grasp)[2])
    sim.close()
    return pts, np.array(qs)


@pytest.mark.parametrize(("content", "grasp"), [("empty", "top"), ("liquid", "side")])
def test_nearby_placements_share_a_posture_family(content: str, grasp: str) -> None:
    pts, qs = _pregrasp_postures(content, grasp)
    near = np.linalg.norm(pts[:, None] - pts[None], axis=-1) < 0.02
    np.fill_diagonal(near, False)
    assert near.sum() > 2 * len(pts)  # the lines do give close pairs
    jump = np.abs(qs[:, None] - qs[None]).max(-1)
    bad = np.argwhere(near & (jump > 0.2))
    assert not len(bad), [(pts[a].tolist(), pts[b].tolist(), round(float(jump[a, b]), 3)) for a, b in bad[:5]]
