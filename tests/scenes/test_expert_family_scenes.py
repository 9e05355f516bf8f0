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


def test_transit_between_families_follows_the_line() -> None:
    """Home (hand down) to the point high above a side grasp: every commanded posture puts the TCP
    on the straight line between the two poses (the joint-space interpolation dipped 24 cm off
    it), and the move ends exactly in the goal posture."""
    from tactilecli.scenes.sim import HOME_Q

    spec = pick("pour", "seen", content="liquid")
    sim = SceneSim([(spec, np.array([0.495, -0.095, spec.height_m / 2 + 0.001]), 0.0)], furniture=("bin", "sink"))
    expert = Expert(sim)
    grasp_p, rot, q_low = expert.pregrasp(0, "side")
    back = -rot[:, 2] * expert.cfg.approach_m
    high = grasp_p + [back[0], back[1], 0.0]
    high[2] = expert.cfg.lift_z_m
    q_high, err = sim.solve_ik(high, rot, q_low, iters=150, rest=q_low)
    assert err < 2e-3
    p0, _ = expert._fk(np.asarray(HOME_Q))
    p1, _ = expert._fk(q_high)
    assert float(np.abs(q_high - np.asarray(HOME_Q)).max()) > 1.0  # a change of family
    path = np.array([expert._fk(a[:7])[0] for a in expert.transit(q_high)])
    seg = (p1 - p0) / np.linalg.norm(p1 - p0)
    t = np.clip((path - p0) @ seg, 0.0, np.linalg.norm(p1 - p0))
    off_line = np.linalg.norm(path - (p0 + t[:, None] * seg), axis=1)
    assert off_line.max() < 0.005, off_line.max()
    np.testing.assert_array_equal(expert.q, q_high)
    naive = np.array([expert._fk(np.asarray(HOME_Q) + s * (q_high - np.asarray(HOME_Q)))[0][2] for s in np.linspace(0, 1, 21)])
    assert naive.min() < 0.25  # what the plain joint-space move did
    sim.close()
