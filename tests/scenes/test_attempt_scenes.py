"""Decision from the attempted strategy: what the robot commands, whether or not the grasp holds.

Scripted trajectories: the expert (right strategy, grasp holds), the expert with a strategy that
is wrong for the object, and the expert with a gripper that closes short of the object (the
weld is never made, like a policy closing a little beside the grasp point): the decision is
scored from the commanded close / tilt / open, overall success stays strict.
"""

from __future__ import annotations

import numpy as np

from tactilecli.scenes.expert import ExpertConfig
from tactilecli.scenes.tasks import sample_objects

from .conftest import pick, placed
from .test_success_scenes import _run

#: Commanded width 5 mm *above* the object's width: the fingers close but never grip.
ON_AIR = ExpertConfig(squeeze_m=-0.005)


def test_pour_expert_attempt_is_scored_from_the_commands() -> None:
    filled = pick("pour", "seen", content="liquid")
    env, res = _run("pour", [placed(filled, xy=(0.5, 0.05))])
    obj = res.per_object[0]
    assert obj["executed_strategy"] == obj["held_strategy"] == "side_pour_recycle"
    assert res.decision_success and res.overall_success, obj
    closes = [e for e in env.sim.attempts.events if e["event"] == "close" and e["object"] == 0]
    assert closes and closes[0]["kind"] == "side"
    assert env.sim.attempts.tilted_over_sink[0]


def test_pour_close_on_air_counts_the_decision_not_the_success() -> None:
    filled = pick("pour", "seen", content="liquid")
    env, res = _run("pour", [placed(filled, xy=(0.5, 0.05))], config=ON_AIR)
    obj = res.per_object[0]
    assert not any(e["event"] == "grasp" for e in env.sim.grasp.history)  # the grasp never held
    assert obj["executed_strategy"] == "side_pour_recycle" and obj["decision"], obj
    assert obj["held_strategy"] == "none_recycle"
    assert not obj["success"] and obj["reason"] == "never grasped"


def test_pour_wrong_strategy_on_air_is_a_wrong_decision() -> None:
    filled = pick("pour", "seen", content="liquid")
    _, res = _run("pour", [placed(filled, xy=(0.5, 0.05))], strategies=["top_recycle"], config=ON_AIR)
    obj = res.per_object[0]
    assert obj["executed_strategy"] == "top_recycle"
    assert not obj["decision"] and not obj["success"]


def test_rearrange_close_on_air_scores_approach_and_release_region(rigid_liquid) -> None:
    env, res = _run("rearrange", [placed(rigid_liquid)], config=ON_AIR)
    obj = res.per_object[0]
    assert obj["executed_strategy"] == "top_liquid" and obj["decision"], obj
    assert not obj["success"] and obj["reason"].startswith("never grasped")
    opened = [e for e in env.sim.attempts.events if e["event"] == "open"]
    assert opened and opened[0]["region"] == "liquid"


def test_rearrange_wrong_attempt_on_air(rigid_liquid) -> None:
    _, res = _run("rearrange", [placed(rigid_liquid)], strategies=["top_granular"], config=ON_AIR)
    obj = res.per_object[0]
    assert obj["executed_strategy"] == "top_granular"
    assert not obj["decision"] and not obj["success"]


def test_untouched_object_has_no_attempt(rigid_liquid) -> None:
    env = _run("rearrange", [placed(rigid_liquid)], strategies=["top_liquid"])[0]
    # a second, scripted-idle scene: no command at all
    from tactilecli.scenes.env import make_env

    idle = make_env("rearrange", objects="seen", seed=0, render=False, audio=False)
    idle.reset(placements=[placed(rigid_liquid)])
    for _ in range(5):
        idle.step(idle.sim.target)
    obj = idle.result().per_object[0]
    assert obj["executed_strategy"] == "none_none" and not obj["decision"]
    assert env.result().per_object[0]["decision"]


def test_open_box_knob_approach_on_air_is_the_decision() -> None:
    rng = np.random.default_rng(3)
    boxes = sample_objects("open-box", "seen", rng)
    heavy = next(k for k, b in enumerate(boxes) if b[0].content != "empty")
    env, res = _run("open-box", boxes, config=ExpertConfig(squeeze_m=-0.008))
    row = res.per_object[heavy]
    assert row["executed_strategy"] == "open" and row["decision"], row
    assert not row["success"]  # the knob was never held: the tray stays shut
    others = [r for k, r in enumerate(res.per_object) if k != heavy]
    assert all(r["executed_strategy"] == "skip" and r["decision"] for r in others)


def test_the_nearest_close_says_where_the_hand_closed(rigid_liquid) -> None:
    env, res = _run("rearrange", [placed(rigid_liquid)])
    close = res.per_object[0]["close"]
    first = env.sim.attempts.first_close(0)
    assert close is not None and close["near"] and close["kind"] == first["kind"] == "top"
    radial = float(np.hypot(*close["offset_m"][:2]))
    assert radial < 0.02 and close["object_tilt_deg"] < 10  # a top grasp over the standing container
    # the same object, the gripper closed at the home pose: far away, not near, the true offset
    from tactilecli.scenes.env import make_env

    env = make_env("rearrange", objects="seen", seed=0, render=False, audio=False)
    env.reset(placements=[placed(rigid_liquid)])
    target = env.sim.target.copy()
    for width in (0.08, 0.08, 0.0, 0.0):
        target[7] = width
        env.step(target)
    close = env.result().per_object[0]["close"]
    tcp, _ = env.sim.tcp_pose()
    pos, _ = env.sim.object_pose(0)
    assert close is not None and not close["near"]
    assert np.allclose(close["offset_m"], tcp - pos, atol=0.01)
    assert np.linalg.norm(close["offset_m"]) > 0.1
    idle = make_env("rearrange", objects="seen", seed=0, render=False, audio=False)
    idle.reset(placements=[placed(rigid_liquid)])
    idle.step(idle.sim.target)
    assert idle.result().per_object[0]["close"] is None  # never closed


def test_a_gradual_open_is_a_release_not_a_slip(rigid_liquid) -> None:
    """A policy opens the gripper over several steps (averaged chunks), not in one jump as the
    expert does: the fingers pass through the widths between squeezing and clear. Once the
    command reaches the object's width there is no squeeze, and the hand has let go: "opened",
    over the region under the hand, never a "slip" of a grip with no normal force."""
    from tactilecli.scenes.expert import Expert

    original = Expert.grip

    def gradual(self, width, steps=None):
        if width > self.width + 1e-6:  # opening: 1 mm a step up to the goal
            while self.width < width - 1e-6:
                self.width = min(width, self.width + 0.001)
                yield self._action()
        yield from original(self, width, steps)

    Expert.grip = gradual  # type: ignore[method-assign]
    try:
        env, res = _run("rearrange", [placed(rigid_liquid)])
    finally:
        Expert.grip = original  # type: ignore[method-assign]
    lets_go = [e for e in env.sim.grasp.history if e["event"] in ("opened", "slipped")]
    assert [e["event"] for e in lets_go] == ["opened"], env.sim.grasp.history
    obj = res.per_object[0]
    assert obj["held_strategy"] == obj["executed_strategy"] == "top_liquid"
    assert res.overall_success, obj
