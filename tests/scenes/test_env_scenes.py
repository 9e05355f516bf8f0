"""The task environment: observation shapes, determinism, errors, audio during contacts."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tactilecli.errors import ConfigError
from tactilecli.scenes import make_env
from tactilecli.scenes.expert import Expert
from tactilecli.scenes.sim import retained_fraction

from .conftest import placed


def test_reset_and_step_shapes() -> None:
    env = make_env("rearrange", objects="seen", seed=1, image_size=(32, 40))
    obs = env.reset()
    assert obs.qpos.shape == (8,) and obs.qpos.dtype == np.float32
    assert obs.ext.shape == (32, 40, 3) and obs.ext.dtype == np.uint8 and obs.ext.std() > 5  # a real picture
    assert obs.wrist.shape == (32, 40, 3)
    assert obs.mel is not None and obs.mel.shape == (2, 64, 139)
    assert len(obs.objects) == 3 and all(o.xyz.shape == (3,) for o in obs.objects)
    action = obs.qpos.astype(np.float64).copy()
    action[7] = 0.03
    for _ in range(3):
        obs = env.step(action)
    assert obs.step == 3 and obs.audio is not None and obs.audio.shape == (2940, 2) and obs.audio.dtype == np.int16
    assert obs.qpos[7] < 0.07  # the gripper follows the width command
    assert env.render_strip().shape[0] == 32
    res = env.result()
    assert len(res.per_object) == 3 and not res.overall_success


def test_same_seed_same_episode() -> None:
    a = make_env("pour", seed=5, render=False, mel=False)
    b = make_env("pour", seed=5, render=False, mel=False)
    oa, ob = a.reset(), b.reset()
    assert [o.object_id for o in oa.objects] == [o.object_id for o in ob.objects]
    act = oa.qpos.astype(np.float64) + 0.05
    for _ in range(4):
        oa, ob = a.step(act), b.step(act)
    np.testing.assert_array_equal(oa.qpos, ob.qpos)
    np.testing.assert_array_equal(oa.audio, ob.audio)
    c = make_env("pour", seed=6, render=False, mel=False)
    c.reset(), c.reset()
    assert a.episode == 0 and c.episode == 1


def test_step_errors() -> None:
    env = make_env("pour", render=False, audio=False, max_steps=2)
    with pytest.raises(ConfigError, match="call reset"):
        env.step(np.zeros(8))
    obs = env.reset()
    with pytest.raises(ConfigError, match="expected 8 finite values"):
        env.step(np.zeros(7))
    with pytest.raises(ConfigError, match="expected 8 finite values"):
        env.step(np.full(8, np.nan))
    env.step(obs.qpos)
    env.step(obs.qpos)
    with pytest.raises(ConfigError, match="max_steps 2"):
        env.step(obs.qpos)
    with pytest.raises(ConfigError, match="image_size"):
        make_env("pour", image_size=(8, 8))
    with pytest.raises(ConfigError, match="task 'fold'"):
        make_env("fold")


def test_microphones_hear_the_grasp(rigid_liquid) -> None:
    """Closing on an object and lifting it is louder at the fingertips than standing still."""
    env = make_env("rearrange", seed=0, render=False, mel=True)
    env.reset(placements=[placed(rigid_liquid)])
    idle = [env.step(env.sim.target).audio for _ in range(4)]
    expert = Expert(env.sim)
    loud = []
    for action in expert.pick(0, "top"):
        obs = env.step(action)
        loud.append(obs.audio)
    assert env.sim.grasp.index == 0
    rms = lambda chunks: float(np.sqrt(np.mean(np.concatenate(chunks).astype(np.float64) ** 2)))  # noqa: E731
    assert rms(loud) > 1.5 * rms(idle)
    assert obs.mel is not None and np.isfinite(obs.mel).all() and obs.mel.max() > obs.mel.min()


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 3.0), st.floats(0.02, 0.06), st.floats(0.05, 0.3))
def test_retained_fraction_is_a_monotone_fraction(theta: float, radius: float, height: float) -> None:
    f = retained_fraction(theta, radius=radius, height=height)
    assert 0.0 <= f <= 1.0
    assert retained_fraction(theta + 0.05, radius=radius, height=height) <= f + 1e-12
    assert retained_fraction(0.0, radius=radius, height=height) == 1.0
    assert retained_fraction(np.pi / 2, radius=radius, height=height) == 0.0


@pytest.mark.slow
def test_exploration_of_a_scene_object_is_the_same_world_object(tmp_path) -> None:
    from tactilecli.recording import read_recording

    env = make_env("pour", seed=2, render=False, audio=False)
    env.reset()
    path = env.exploration(0, eps=["shake"], seed=1, out=tmp_path / "explore.mcap")
    rec = read_recording(path)
    spec = env.sim.specs[0]
    facts = rec.metadata["tactilecli.object"]
    assert facts["object_id"] == spec.source.object_id
    assert (facts["content"], facts["fill"], facts["rigidity"]) == (spec.content, spec.fill, spec.rigidity)
    assert {e.ep for e in rec.events} == {"shake"}
    with pytest.raises(ConfigError, match="object index 3"):
        env.exploration(3, out=tmp_path / "x.mcap")
