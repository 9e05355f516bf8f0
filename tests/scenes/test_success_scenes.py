"""Success checkers on scripted good and bad episodes: bad ones fail for the right reason.

Single-object scenes (``reset(placements=...)``) keep each episode to a few hundred physics
steps; rendering and audio are off (they do not affect the physics).
"""

from __future__ import annotations

import numpy as np
import pytest

from tactilecli.scenes.env import make_env
from tactilecli.scenes.episode import run_expert
from tactilecli.scenes.expert import Expert, ExpertConfig
from tactilecli.scenes.tasks import check_episode

from .conftest import pick, placed


def _run(task: str, placements, strategies=None, config: ExpertConfig | None = None, seed: int = 0):
    env = make_env(task, objects="seen", seed=seed, render=False, audio=False)
    env.reset(placements=placements)
    if config is not None:
        original = Expert.__init__

        def patched(self, sim, cfg=None):  # the expert with other settings (a careless operator)
            original(self, sim, config)

        Expert.__init__ = patched  # type: ignore[method-assign]
        try:
            run_expert(env, strategies=strategies)
        finally:
            Expert.__init__ = original  # type: ignore[method-assign]
    else:
        run_expert(env, strategies=strategies)
    return env, env.result()


def test_rearrange_good_top_grasp_into_its_slot(rigid_liquid) -> None:
    env, res = _run("rearrange", [placed(rigid_liquid)])
    assert res.decision_success and res.overall_success, res.per_object
    obj = res.per_object[0]
    assert obj["expected_strategy"] == obj["executed_strategy"] == "top_liquid"
    pos, _ = env.sim.object_pose(0)
    assert env.sim.tilt(0) < 0.3 and pos[2] > 0.06  # standing on the raised slot floor


def test_rearrange_good_side_grasp_of_deformable_filled(deformable_filled) -> None:
    _, res = _run("rearrange", [placed(deformable_filled, xy=(0.55, 0.0))])
    assert res.overall_success, res.per_object
    assert res.per_object[0]["executed_strategy"].startswith("side_")


def test_rearrange_top_grasp_on_deformable_filled_slips(deformable_filled) -> None:
    place = deformable_filled.content
    env, res = _run("rearrange", [placed(deformable_filled, xy=(0.55, 0.0))], strategies=[f"top_{place}"])
    obj = res.per_object[0]
    assert not res.decision_success and not res.overall_success
    assert obj["reason"] == "wrong grasp: top, expected side"
    events = [e["event"] for e in env.sim.grasp.history]
    assert "slipped" in events  # the physical consequence: the collapsing shell lets go
    assert env.sim.object_pose(0)[0][2] < 0.1  # it never left the table


def test_rearrange_wrong_place_is_a_decision_failure(rigid_liquid) -> None:
    _, res = _run("rearrange", [placed(rigid_liquid)], strategies=["top_granular"])
    obj = res.per_object[0]
    assert not res.decision_success
    assert obj["executed_strategy"] == "top_granular"
    assert obj["reason"] == "wrong place: released over granular, expected liquid"


def test_rearrange_weak_grip_drops_heavy_object_in_transport() -> None:
    from tactilecli.scenes._spec import FRICTION
    from tactilecli.scenes.sim import K_GRIP
    from tactilecli.scenes.tasks import object_pool

    heavy = max((s for s in object_pool("rearrange", "seen") if s.rigidity == "rigid"), key=lambda s: s.mass_kg)
    # A squeeze whose friction capacity is 85% of the object's weight: it cannot even lift it.
    squeeze = 0.85 * heavy.mass_kg * 9.81 / (2 * FRICTION[heavy.material]) / K_GRIP
    assert squeeze > 0.002  # still closes past the object's width, so the grasp is made
    _, res = _run("rearrange", [placed(heavy)], config=ExpertConfig(squeeze_m=squeeze))
    obj = res.per_object[0]
    assert res.decision_success and not res.overall_success  # right decision, failed execution
    assert obj["reason"].startswith("slipped from a top grasp"), obj["reason"]


def test_rearrange_untouched_object_is_not_grasped(rigid_liquid) -> None:
    env = make_env("rearrange", objects="seen", seed=0, render=False, audio=False)
    env.reset(placements=[placed(rigid_liquid)])
    for _ in range(5):
        env.step(env.sim.target)
    res = env.result()
    assert not res.overall_success and res.per_object[0]["reason"] == "never grasped"


@pytest.mark.slow
def test_pour_good_filled_and_empty() -> None:
    filled = pick("pour", "seen", content="liquid")
    env, res = _run("pour", [placed(filled, xy=(0.5, 0.05))])
    assert res.overall_success, res.per_object
    assert env.sim.content_left[0] < 0.05 * filled.content_mass_kg
    assert env.sim.poured_kg[0] > 0.8 * filled.content_mass_kg  # into the sink, not on the table
    empty = pick("pour", "seen", content="empty")
    _, res = _run("pour", [placed(empty, xy=(0.5, 0.05))])
    assert res.overall_success and res.per_object[0]["executed_strategy"] == "top_recycle", res.per_object


@pytest.mark.slow
def test_pour_that_stops_short() -> None:
    filled = pick("pour", "seen", content="liquid")
    env, res = _run("pour", [placed(filled, xy=(0.5, 0.05))], config=ExpertConfig(pour_angle_rad=1.2, pour_max_s=0.3))
    obj = res.per_object[0]
    assert obj["executed_strategy"] == "side_pour_recycle" and res.decision_success  # it did try to pour
    assert not res.overall_success
    assert obj["reason"].startswith("pour stopped short"), obj["reason"]
    assert env.sim.content_left[0] > 0.2 * filled.content_mass_kg


def test_pour_empty_strategy_on_filled_container_is_wrong() -> None:
    filled = pick("pour", "seen", content="liquid")
    _, res = _run("pour", [placed(filled, xy=(0.5, 0.05))], strategies=["top_recycle"])
    assert not res.decision_success
    assert res.per_object[0]["reason"] == "wrong strategy: top_recycle, expected side_pour_recycle"


@pytest.mark.slow
def test_open_box_good_and_wrong_box() -> None:
    rng = np.random.default_rng(3)
    from tactilecli.scenes.tasks import sample_objects

    boxes = sample_objects("open-box", "seen", rng)
    heavy = next(i for i, (s, _, _) in enumerate(boxes) if s.content != "empty")
    env, res = _run("open-box", boxes)
    assert res.decision_success and res.overall_success, res.per_object
    assert env.sim.tray_opening(heavy) > 0.06
    wrong = ["skip"] * 4
    wrong[(heavy + 1) % 4] = "open"
    env, res = _run("open-box", boxes, strategies=wrong)
    assert not res.decision_success and not res.overall_success
    reasons = {p["expected_strategy"]: p["reason"] for p in res.per_object if not p["success"]}
    assert reasons["open"] == "wrong decision: skip, expected open"
    assert reasons["skip"] == "wrong decision: open, expected skip"
    assert env.sim.tray_opening(heavy) < 0.01


def test_checker_reports_a_diverged_simulation(rigid_liquid) -> None:
    env = make_env("rearrange", objects="seen", seed=0, render=False, audio=False)
    env.reset(placements=[placed(rigid_liquid)])
    env.sim.unstable = True
    res = check_episode("rearrange", env.sim, env.initial)
    assert not res.overall_success and "diverged" in res.per_object[0]["reason"]


def test_pour_tilts_back_higher_than_it_tilted() -> None:
    """The expert's upright poses over the sink before and after the pour differ (the tilt back
    rises ``pour_lift_m``): a policy that sees only the present state can tell the pour is done."""
    from tactilecli.scenes.sim import SINK

    filled = pick("pour", "seen", content="liquid")
    env = make_env("pour", objects="seen", seed=0, render=False, audio=False)
    env.reset(placements=[placed(filled, xy=(0.5, 0.05))])
    trace: list[tuple[float, float]] = []  # (tilt in degrees, TCP height) while held over the sink
    step = env.step

    def traced(action):
        obs = step(action)
        s = env.sim
        pos, _ = s.object_pose(0)
        if s.grasp.index == 0 and SINK.contains_xy(pos[:2]):
            trace.append((float(np.degrees(s.tilt(0))), float(s.tcp_pose()[0][2])))
        return obs

    env.step = traced  # type: ignore[method-assign]
    run_expert(env)
    assert env.result().overall_success
    tilts, z = np.array(trace).T
    poured = np.flatnonzero(tilts > 45)
    assert len(poured), "never tilted over the sink"
    before = z[: poured[0]][tilts[: poured[0]] < 10]
    after = z[poured[-1] + 1:][tilts[poured[-1] + 1:] < 10]
    assert len(before) and len(after)
    # the first upright pose after the pour against the last one before it
    assert after[0] - before[-1] > 0.6 * ExpertConfig().pour_lift_m
    # tilting back passes every angle higher than tilting down passed it (the two ways apart)
    full = np.flatnonzero(tilts > tilts.max() - 5)  # at the pour angle
    down_t, down_z = tilts[: full[0]], z[: full[0]]
    back = np.arange(len(tilts)) > full[-1]
    compared = 0
    for t_back, z_back in zip(tilts[back], z[back], strict=True):
        near = np.abs(down_t - t_back) < 5
        if 20 < t_back < tilts.max() - 10 and near.any():
            compared += 1
            assert z_back - down_z[near].max() > 0.6 * ExpertConfig().pour_lift_m, (t_back, z_back)
    assert compared >= 5


def test_every_segment_starts_at_home() -> None:
    """Two objects: the second segment starts in HOME_Q, after a recorded return in no segment
    (it would otherwise start in DONE_Q, where the first segment idled)."""
    from tactilecli.scenes.build import DONE_Q, HOME_Q

    env = make_env("rearrange", objects="seen", seed=0, render=False, audio=False)
    env.reset(placements=[placed(pick("rearrange", "seen", rigidity="rigid"), xy=(0.5, -0.12)),
                          placed(pick("rearrange", "seen", rigidity="rigid"), xy=(0.55, 0.12))])
    steps = []
    segments = run_expert(env, on_step=steps.append)
    assert len(segments) == 2 and env.result().overall_success
    a, b = segments
    end_a = a.first_step + a.n_steps
    between = steps[end_a:b.first_step]
    assert len(between) > 8 and all(r.segment == -1 for r in between)
    assert [r.step for r in steps] == list(range(len(steps)))
    np.testing.assert_allclose(steps[end_a - 1].obs.qpos[:7], DONE_Q, atol=0.02)
    for seg in segments:
        np.testing.assert_allclose(steps[seg.first_step].obs.qpos[:7], HOME_Q, atol=0.02)
        assert {r.segment for r in steps[seg.first_step:seg.first_step + seg.n_steps]} == {seg.index}


def test_side_grasp_reaches_a_tall_container_without_touching_it() -> None:
    """On its way from home to the side grasp the hand stays clear of the container: a joint-space
    move between the two posture families swung the hand down to 16 cm over the table, through a
    14.5 cm container beside the goal, and knocked it over before the grasp."""
    from tactilecli.scenes.tasks import object_pool

    tall = max((s for s in object_pool("pour", "seen") if s.content == "liquid"), key=lambda s: s.height_m)
    assert tall.height_m > 0.14
    env = make_env("pour", objects="seen", seed=0, render=False, audio=False)
    env.reset(placements=[placed(tall, xy=(0.495, -0.095), yaw=0.0)])
    start = env.sim.object_pose(0)[0].copy()
    moved: list[float] = []
    closed = False
    step = env.step

    def traced(action):
        nonlocal closed
        closed = closed or action[7] < 2 * tall.radius_m
        if not closed:
            moved.append(float(np.linalg.norm(env.sim.object_pose(0)[0] - start)))
        return step(action)

    env.step = traced  # type: ignore[method-assign]
    run_expert(env)
    assert max(moved) < 0.005, f"the container moved {100 * max(moved):.1f} cm before the grasp"
    assert env.result().overall_success
