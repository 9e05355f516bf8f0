"""Object-frame actions (``model.tcp_action``): the TCP pose of each action's joint targets,
relative to the object, is learned beside the joints and executed through IK."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tactilecli.errors import ConfigError
from tactilecli.policy import PolicyRunner, evaluate_policy, load_policy, train_policy
from tactilecli.policy.act.configuration import ACTConfig, preset_config
from tactilecli.policy.act.keys import ACTION
from tactilecli.policy.data import DemoSampler, open_demos
from tactilecli.scenes.build import HOME_Q
from tactilecli.scenes.kinematics import rotation_from_columns, tcp_features, tcp_ik
from tests.policy.scene_double import DoubleEnv
from tests.policy.test_policy_state import SMALL

TCP_SMALL = {"model": {**SMALL["model"], "tcp_action": True}, "train": SMALL["train"]}


def test_config_widens_the_action_and_refuses_what_cannot_work() -> None:
    cfg = preset_config("state", context="oracle", overrides={"model.tcp_action": True})
    assert cfg.model.tcp_action and cfg.model.action_dim == 17
    assert preset_config("state", context="oracle").model.action_dim == 8
    with pytest.raises(ConfigError, match="tcp_action applies to model.obs 'state'"):
        preset_config("cpu", context="oracle", overrides={"model.tcp_action": True})
    with pytest.raises(ConfigError, match="action_dim=8: expected 17"):
        ACTConfig(obs="state", tcp_action=True)
    with pytest.raises(ConfigError, match="action_dim=17: expected 8"):
        ACTConfig(obs="state", action_dim=17)


def test_ik_reaches_a_pose_and_keeps_the_seed_posture() -> None:
    q = np.asarray(HOME_Q) + np.array([0.3, 0.2, -0.1, 0.3, 0.2, -0.2, 0.5])
    f = tcp_features(q)[0]
    rot = rotation_from_columns(f[3:])
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-6)
    np.testing.assert_allclose(rot[:, 0], f[3:6], atol=1e-6)
    goal = f[:3] + np.array([0.02, -0.03, 0.01])
    q2, err = tcp_ik(goal, rot, q + 0.05)
    assert err < 1e-3
    g = tcp_features(q2)[0]
    np.testing.assert_allclose(g[:3], goal, atol=1e-3)
    np.testing.assert_allclose(g[3:], f[3:], atol=2e-2)
    assert float(np.abs(q2 - q).max()) < 0.3  # the seed's family, not another IK branch
    # a predicted pair of columns is not orthonormal: Gram-Schmidt makes it a rotation
    noisy = rotation_from_columns(f[3:] + np.random.default_rng(0).normal(0, 0.05, 6))
    np.testing.assert_allclose(noisy.T @ noisy, np.eye(3), atol=1e-6)
    assert np.linalg.det(noisy) == pytest.approx(1.0, abs=1e-6)


def test_sampler_adds_the_object_frame_tcp_pose(demoset: Path) -> None:
    demos = open_demos(demoset)
    ids = np.arange(len(demos.segments))
    plain = DemoSampler(demos, ids, 8, images=False, mel=False)
    obj = DemoSampler(demos, ids, 8, images=False, mel=False, tcp_action=True)
    base = DemoSampler(demos, ids, 8, images=False, mel=False, tcp_action=True, object_frame=False)
    rows = np.array([0, 5, len(obj) - 1])
    a, b, c = (s.gather(rows)[ACTION] for s in (plain, obj, base))
    assert a.shape == (3, 8, 8) and b.shape == (3, 8, 17)
    np.testing.assert_array_equal(b[..., :8], a)
    fk = tcp_features(a.reshape(-1, 8)).reshape(3, 8, 9)
    np.testing.assert_allclose(c[..., 8:], fk, atol=1e-6)
    xyz = demos.object_xyz()[obj.owner[rows]]
    np.testing.assert_allclose(b[..., 8:11], fk[..., :3] - xyz[:, None], atol=1e-6)
    np.testing.assert_allclose(b[..., 11:], fk[..., 3:], atol=1e-6)


@pytest.fixture(scope="module")
def tcp_run(tmp_path_factory: pytest.TempPathFactory, demoset: Path) -> Path:
    run = tmp_path_factory.mktemp("tcp") / "run"
    train_policy(demoset, run, context="oracle", obs="state", overrides=TCP_SMALL)
    return run


def test_training_and_rollout_execute_the_tcp_pose(tcp_run: Path, demoset: Path, tmp_path: Path) -> None:
    cfg = json.loads((tcp_run / "config.json").read_text())
    assert cfg["policy"]["model"]["action_dim"] == 17 and len(cfg["normalizer"]["low"][ACTION]) == 17
    assert len(cfg["idle_action"]) == 8
    metrics = json.loads((tcp_run / "metrics.json").read_text())
    assert all(np.isfinite(e["val_tcp_mm"]) and e["val_tcp_mm"] > 0 for e in metrics["epochs"])

    doc = evaluate_policy(tcp_run, "rearrange", episodes=1, objects="seen", max_steps_per_object=10, obs="state",
                          env_factory=lambda task, **kw: DoubleEnv(task, workdir=tmp_path, **kw))
    assert doc["ik_ms"]["n"] > 0 and doc["ik_ms"]["mean"] > 0 and doc["ik_error_mm"]["max"] >= 0

    # what the runner sends is 7 joints + gripper; its TCP is the predicted pose (object + offset)
    policy = load_policy(tcp_run)
    runner = PolicyRunner(policy)
    demos = open_demos(demoset)
    xyz = demos.object_xyz()[0]
    runner.reset(np.asarray(policy.config.model.context_dim * [0.0], np.float32), xyz)
    obs = SimpleNamespace(qpos=np.asarray(demos.qpos[0], np.float32), mel=None)
    chunk = runner.norm.unscale(ACTION, runner.predict_chunk(obs))
    np.testing.assert_allclose(runner.tcp_targets(chunk[:2]), chunk[:2, 8:11] + xyz, atol=1e-6)
    sent = runner._execute(chunk[0])
    assert sent.shape == (8,) and sent[7] == chunk[0, 7]
    reached = tcp_features(sent)[0, :3]
    if runner.ik_errors_m[-1] < 1e-3:  # a reachable pose: the joints put the TCP there
        np.testing.assert_allclose(reached, chunk[0, 8:11] + xyz, atol=1.5e-3)
    # the follow check reads the executed TCP part, not the joints' FK
    from tactilecli.policy.diagnostics import position_follow

    follow = position_follow(tcp_run, demoset, steps=(0,), segments=2)
    assert len(follow["steps"]["0"]["gains"]) == 2


def test_blend_config_and_sampler(demoset: Path) -> None:
    cfg = preset_config("state", context="oracle", overrides={"model.tcp_action": True, "model.tcp_blend": True})
    assert cfg.model.action_dim == 20
    off = preset_config("state", context="no-position", overrides={"model.tcp_action": True, "model.tcp_blend": True})
    assert not off.model.tcp_blend and off.model.action_dim == 17  # no object frame to blend with
    with pytest.raises(ConfigError, match="tcp_blend=true needs model.tcp_action=true"):
        preset_config("state", context="oracle", overrides={"model.tcp_blend": True})
    with pytest.raises(ConfigError, match="expected 0 <= near < far"):
        preset_config("state", context="oracle", overrides={"model.tcp_action": True, "model.tcp_blend": True,
                                                             "model.blend_near_m": 0.3})
    demos = open_demos(demoset)
    ids = np.arange(len(demos.segments))
    s = DemoSampler(demos, ids, 4, images=False, mel=False, tcp_action=True, tcp_blend=True)
    got = s.gather(np.array([0, 7]))[ACTION]
    assert got.shape == (2, 4, 20)
    fk = tcp_features(got.reshape(-1, 20)[:, :8]).reshape(2, 4, 9)
    np.testing.assert_allclose(got[..., 17:20], fk[..., :3], atol=1e-6)  # the base frame, appended


def test_blend_run_executes_the_object_frame_near_and_the_base_frame_far(demoset: Path, tmp_path: Path) -> None:
    run = tmp_path / "blend"
    train_policy(demoset, run, context="oracle", obs="state",
                 overrides={"model": {**TCP_SMALL["model"], "tcp_blend": True}, "train": SMALL["train"]})
    policy = load_policy(run)
    runner = PolicyRunner(policy)
    xyz = np.array([0.5, 0.1, 0.05], np.float32)
    runner.reset(np.zeros(policy.config.model.context_dim, np.float32), xyz)
    rows = np.zeros((4, 20), np.float32)
    rows[:, 17:20] = [0.3, -0.4, 0.3]  # the base-frame prediction
    rows[0, 8:11] = [0.02, 0.0, 0.1]  # 2 cm from the object: the object frame
    rows[1, 8:11] = [0.0, 0.5, 0.1]  # 50 cm away: the base frame
    rows[2, 8:11] = [0.15, 0.0, 0.1]  # half way between 10 and 20 cm: the mean
    rows[3, 8:11] = [0.0, 0.1, 0.0]  # at the near edge: still the object frame
    got = runner.tcp_targets(rows)
    np.testing.assert_allclose(got[0], xyz + rows[0, 8:11], atol=1e-6)
    np.testing.assert_allclose(got[1], rows[1, 17:20], atol=1e-6)
    np.testing.assert_allclose(got[2], 0.5 * (xyz + rows[2, 8:11]) + 0.5 * rows[2, 17:20], atol=1e-6)
    np.testing.assert_allclose(got[3], xyz + rows[3, 8:11], atol=1e-6)
    doc = evaluate_policy(run, "rearrange", episodes=1, objects="seen", max_steps_per_object=6, obs="state",
                          env_factory=lambda task, **kw: DoubleEnv(task, workdir=tmp_path, **kw))
    assert doc["ik_ms"]["n"] > 0
