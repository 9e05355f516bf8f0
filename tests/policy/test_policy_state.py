"""The camera-free ``--obs state`` policy: FK features, training, cosine lr, rollout, errors."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from tactilecli.errors import ConfigError
from tactilecli.policy import PolicyRunner, evaluate_policy, load_policy, train_policy
from tactilecli.policy.act.configuration import PolicyTrainConfig, preset_config, resolve_obs
from tactilecli.policy.act.processing import _shift
from tactilecli.policy.train import lr_at
from tests.policy.scene_double import DoubleEnv

#: The state preset shrunk to seconds on 2 cores.
SMALL = {"model": {"dim": 32, "n_heads": 2, "ff_dim": 64, "n_encoder_layers": 1, "n_decoder_layers": 1,
                   "n_vae_encoder_layers": 1, "chunk_size": 16, "n_action_steps": 4, "idle_window": 16},
         "train": {"epochs": 3, "batch_size": 16, "max_steps_per_epoch": 6}}


def test_tcp_features_are_the_scene_tcp_pose() -> None:
    from tactilecli.scenes.build import HOME_Q
    from tactilecli.scenes.kinematics import tcp_features
    from tactilecli.scenes.sim import SceneSim

    sim = SceneSim([], furniture=())
    q = np.asarray(HOME_Q) + np.array([0.3, 0.2, -0.1, 0.3, 0.2, -0.2, 0.5])
    sim.reset_arm(q, 0.04)
    pos, rot = sim.tcp_pose()
    f = tcp_features(np.r_[q, 0.04])
    assert f.shape == (1, 9)
    np.testing.assert_allclose(f[0, :3], pos, atol=1e-5)
    np.testing.assert_allclose(f[0, 3:6], rot[:, 0], atol=1e-5)
    np.testing.assert_allclose(f[0, 6:9], rot[:, 1], atol=1e-5)
    # the per-thread MjData keeps no state between calls: rows in any order, on any thread
    rows = np.stack([np.asarray(HOME_Q), q, np.asarray(HOME_Q) - 0.2])
    both = tcp_features(rows)
    np.testing.assert_array_equal(both[1], f[0])
    np.testing.assert_array_equal(np.concatenate([tcp_features(r) for r in rows[::-1]])[::-1], both)
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(2) as pool:
        for got in pool.map(tcp_features, [rows] * 4):
            np.testing.assert_array_equal(got, both)
    with pytest.raises(ConfigError, match="expected \\(N, 7\\)"):
        tcp_features(np.zeros((2, 3)))


def test_resolve_obs() -> None:
    assert resolve_obs("cpu", "state", None) == ("state", {"model.obs": "state"})
    assert resolve_obs("default", "state", {"train": {"lr": 1.0}}) == ("default", {"train.lr": 1.0, "model.obs": "state"})
    assert resolve_obs("default", None, {"train.lr": 1.0}) == ("default", {"train.lr": 1.0})
    assert resolve_obs("cpu", None, None) == ("cpu", {})
    with pytest.raises(ConfigError, match="--obs 'depth'"):
        resolve_obs("cpu", "depth", None)
    with pytest.raises(ConfigError, match="state preset has no cameras"):
        resolve_obs("state", "vision", None)
    cfg = preset_config("state", context="oracle")
    assert cfg.model.obs == "state" and not cfg.model.use_vibro
    assert (cfg.model.chunk_size, cfg.model.n_action_steps) == (32, 8)
    with pytest.raises(ConfigError, match="obs='x'"):
        preset_config("cpu", context="none", overrides={"model": {"obs": "x"}})


def test_cosine_learning_rate() -> None:
    t = PolicyTrainConfig(lr=1e-3, lr_min_fraction=0.1)
    rates = [lr_at(t, k, 11) for k in range(11)]
    assert rates[0] == pytest.approx(1e-3) and rates[-1] == pytest.approx(1e-4)
    assert all(a > b for a, b in zip(rates, rates[1:]))
    assert rates[5] == pytest.approx(0.55e-3)
    assert lr_at(PolicyTrainConfig(lr=1e-3, lr_schedule="constant"), 7, 11) == 1e-3
    with pytest.raises(ConfigError, match="lr_schedule='step'"):
        PolicyTrainConfig(lr_schedule="step")


def test_shift_moves_the_image_by_at_most_the_limit() -> None:
    img = torch.zeros(16, 3, 20, 20)
    img[:, :, 10, 10] = 1.0
    out = _shift(img, 4, torch.Generator().manual_seed(0))
    again = _shift(img, 4, torch.Generator().manual_seed(0))
    assert torch.equal(out, again)
    moved = set()
    for k in range(16):
        ys, xs = torch.nonzero(out[k, 0] == 1.0, as_tuple=True)
        assert len(ys) == 1 and abs(int(ys[0]) - 10) <= 4 and abs(int(xs[0]) - 10) <= 4
        moved.add((int(ys[0]), int(xs[0])))
    assert len(moved) > 4  # the offsets vary


@pytest.fixture(scope="module")
def state_run(tmp_path_factory: pytest.TempPathFactory, demoset: Path) -> Path:
    run = tmp_path_factory.mktemp("state") / "run"
    train_policy(demoset, run, context="oracle", obs="state", overrides=SMALL)
    return run


def test_state_run_trains_without_cameras(state_run: Path) -> None:
    cfg = json.loads((state_run / "config.json").read_text())
    assert cfg["policy"]["preset"] == "state" and cfg["policy"]["model"]["obs"] == "state"
    assert len(cfg["normalizer"]["low"]["tcp"]) == 9
    assert len(cfg["idle_action"]) == 8
    metrics = json.loads((state_run / "metrics.json").read_text())
    lrs = [e["lr"] for e in metrics["epochs"]]
    assert lrs[0] > lrs[1] > lrs[2]  # cosine decay
    policy = load_policy(state_run)
    names = [n for n, _ in policy.model.named_parameters()]
    assert not any(n.startswith(("backbone", "object_pool", "wrist_pool")) for n in names)


def test_state_rollout_and_idle_pose(tmp_path: Path, state_run: Path) -> None:
    made: list[DoubleEnv] = []

    def factory(task: str, **kw: object) -> DoubleEnv:
        assert kw.get("audio") is False  # no microphones simulated for a policy without the vibro token
        env = DoubleEnv(task, workdir=tmp_path, **kw)  # type: ignore[arg-type]
        made.append(env)
        return env

    doc = evaluate_policy(state_run, "rearrange", episodes=2, objects="seen", env_factory=factory,
                          max_steps_per_object=12, obs="state")
    assert doc["decision"]["total"] == 6 and doc["decision"]["ci95"] is not None
    assert made and made[0].closed
    with pytest.raises(ConfigError, match="observes 'state'"):
        evaluate_policy(state_run, "rearrange", episodes=1, objects="seen", env_factory=factory, obs="vision")
    # a chunk that holds still at the current joints, away from the pose segments end in, is not idle
    runner = PolicyRunner(load_policy(state_run), idle_tolerance=0.5)
    obs = made[0].reset()
    still = np.repeat(np.asarray(obs.qpos, np.float32)[None], 16, axis=0)
    runner.idle_action = still[0] + 20.0
    assert not runner._is_idle(still, obs)
    runner.idle_action = still[0].copy()
    assert runner._is_idle(still, obs)


@pytest.mark.slow
def test_cli_trains_and_checks_obs_state(tmp_path: Path, demoset: Path) -> None:
    run = tmp_path / "run"
    sets = [a for k, v in SMALL["model"].items() for a in ("--set", f"model.{k}={json.dumps(v)}")]
    cmd = [sys.executable, "-m", "tactilecli.cli.main", "train-policy", str(demoset), "--context", "none",
           "--obs", "state", "--out", str(run), "--epochs", "1", "--set", "train.max_steps_per_epoch=2", *sets]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert json.loads((run / "config.json").read_text())["policy"]["model"]["obs"] == "state"
    bad = subprocess.run([sys.executable, "-m", "tactilecli.cli.main", "train-policy", str(demoset), "--context",
                          "none", "--obs", "vision", "--preset", "state", "--out", str(tmp_path / "r2")],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 1 and "state preset has no cameras" in bad.stdout + bad.stderr
    assert "Traceback" not in bad.stdout + bad.stderr


def test_relative_position_is_the_object_seen_from_the_hand() -> None:
    """The state preset adds (object xyz - TCP xyz) / 0.25 m; the model's output depends on it;
    it is off without a position and refused for a vision policy."""
    from tactilecli.features.normalizer import Normalizer
    from tactilecli.policy.act.keys import OBJECT_REL, QPOS, TCP
    from tactilecli.policy.act.modeling import ContextACT
    from tactilecli.policy.act.processing import make_batch

    cfg = preset_config("state", context="oracle", data={"context_dim": 4})
    assert cfg.model.relative_position
    assert not preset_config("state", context="no-position", data={"context_dim": 4}).model.relative_position
    with pytest.raises(ConfigError, match="relative_position applies to model.obs 'state'"):
        preset_config("cpu", context="oracle", overrides={"model.relative_position": True})
    rng = np.random.default_rng(0)
    qpos = rng.uniform(-1, 1, (3, 8)).astype(np.float32)
    tcp = rng.uniform(-0.5, 0.5, (3, 9)).astype(np.float32)
    xyz = rng.uniform(-0.5, 0.5, (3, 3)).astype(np.float32)
    lo, hi = -np.ones(9, np.float32), np.ones(9, np.float32)
    norm = Normalizer(low={QPOS: lo[:8], TCP: lo, "object_xyz": lo[:3]}, high={QPOS: hi[:8], TCP: hi, "object_xyz": hi[:3]})
    contexts = np.zeros((3, 4), np.float32)
    contexts.flags.writeable = False  # as a rollout's context arrives (a view of stored anchors)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # torch warns on a tensor over a read-only array
        batch = make_batch({QPOS: qpos, TCP: tcp}, contexts, xyz, norm)
    np.testing.assert_allclose(batch[OBJECT_REL].numpy(), (xyz - tcp[:, :3]) / 0.25, rtol=1e-6)
    torch.manual_seed(0)
    model = ContextACT(cfg.model).eval()
    with torch.no_grad():
        a = model.decode_actions(batch, torch.zeros(3, cfg.model.latent_dim))
        moved = dict(batch, **{OBJECT_REL: batch[OBJECT_REL] + 0.4})
        b = model.decode_actions(moved, torch.zeros(3, cfg.model.latent_dim))
    assert model.proprio_proj.in_features == 8 + 9 + 3
    assert not torch.allclose(a, b)


def test_position_follow_measures_the_policy_and_refuses_what_it_cannot(
        state_run: Path, oracle_run: Path, rep_run: Path, demoset: Path, tmp_path: Path) -> None:
    from tactilecli.policy.diagnostics import position_follow

    doc = position_follow(state_run, demoset, steps=(0, 5, 10_000), segments=3)
    assert doc["axis"] == "y" and doc["shift_m"] == 0.08 and len(doc["segments"]) == 3
    assert len(doc["steps"]["0"]["gains"]) == 3 and np.isfinite(doc["steps"]["5"]["mean"])
    assert doc["steps"]["10000"] == {"gains": [], "mean": None}  # past every segment's end
    # the gain is the motion of the chunk's end over the motion of the object: re-derive one
    from types import SimpleNamespace

    from tactilecli.policy.act.keys import ACTION
    from tactilecli.policy.checkpoint import load_anchors
    from tactilecli.policy.context import make_provider
    from tactilecli.policy.runtime import PolicyRunner
    from tactilecli.scenes.kinematics import tcp_features

    policy = load_policy(state_run)
    runner = PolicyRunner(policy)
    from tactilecli.policy.data import open_demos

    demos = open_demos(demoset)
    ctx = make_provider(policy.config.context, None, anchors=load_anchors(state_run)).training(demos.labels(0), np.random.default_rng(0))
    obs = SimpleNamespace(qpos=np.asarray(demos.qpos[int(demos.segments["first_step"].iloc[0])], np.float32), mel=None)
    ends = []
    for dy in (-0.08, 0.08):
        runner.reset(ctx, demos.object_xyz()[0] + np.array([0, dy, 0], np.float32))
        ends.append(tcp_features(runner.norm.unscale(ACTION, runner.predict_chunk(obs))[-1:, :7])[0, 1])
    assert doc["steps"]["0"]["gains"][0] == pytest.approx((ends[1] - ends[0]) / 0.16, abs=1e-3)
    with pytest.raises(ConfigError, match="expected one of x, y, z"):
        position_follow(state_run, demoset, axis="w")
    with pytest.raises(ConfigError, match="expected a positive distance"):
        position_follow(state_run, demoset, shift_m=0)
    with pytest.raises(ConfigError, match="needs model.obs 'state'"):
        position_follow(oracle_run, demoset)  # a vision policy
    nopos = tmp_path / "nopos"
    train_policy(demoset, nopos, context="no-position", rep=rep_run, obs="state", overrides=SMALL)
    with pytest.raises(ConfigError, match="gives the policy no object position to follow"):
        position_follow(nopos, demoset)


def test_mel_reliance_measures_the_window_and_refuses_what_it_cannot(
        state_run: Path, demoset: Path, tmp_path: Path) -> None:
    from safetensors.torch import load_file, save_file

    from tactilecli.policy.diagnostics import mel_reliance

    run = tmp_path / "token"
    small = {"model": {**SMALL["model"], "use_vibro": True, "vibro_widths": (4, 8), "vibro_dim": 16},
             "train": SMALL["train"]}
    train_policy(demoset, run, context="oracle", obs="state", overrides=small)
    doc = mel_reliance(run, demoset, lags=(1, 4), rows=64)
    assert doc["executed_steps"] == 4 and 0 < doc["rows"] <= 64
    assert list(doc["errors"]) == ["own", "lag_1", "lag_4", "other_step", "mean_window"]
    assert all(np.isfinite(v["joint_rad"]) and v["joint_rad"] > 0 for v in doc["errors"].values())
    assert doc["errors"]["other_step"] != doc["errors"]["own"]  # the trained token reads the window
    assert mel_reliance(run, demoset, lags=(1, 4), rows=64) == doc  # seeded
    # a token that cannot see the window: every window gives the same error
    weights = load_file(str(run / "model.safetensors"))
    for name in weights:
        if name.startswith("model.vibro_proj."):
            weights[name] = torch.zeros_like(weights[name])
    save_file(weights, str(run / "model.safetensors"))
    deaf = mel_reliance(run, demoset, lags=(1, 4), rows=64)["errors"]
    assert all(v == deaf["own"] for v in deaf.values()), deaf
    with pytest.raises(ConfigError, match="no vibrotactile token"):
        mel_reliance(state_run, demoset)
    with pytest.raises(ConfigError, match="lags >= 1 step"):
        mel_reliance(run, demoset, lags=(0,))


def test_mel_jitter_moves_only_a_token_policy(demoset: Path, tmp_path: Path) -> None:
    from safetensors.torch import load_file

    token = {"model": {**SMALL["model"], "use_vibro": True, "vibro_widths": (4, 8), "vibro_dim": 16},
             "train": {**SMALL["train"], "epochs": 1}}
    plain = {"model": SMALL["model"], "train": {**SMALL["train"], "epochs": 1}}
    runs = {}
    for name, over, jitter in (("t0", token, 0), ("t4", token, 4), ("p0", plain, 0), ("p4", plain, 4)):
        ov = {"model": over["model"], "train": {**over["train"], "mel_jitter_steps": jitter}}
        train_policy(demoset, tmp_path / name, context="oracle", obs="state", overrides=ov)
        runs[name] = load_file(str(tmp_path / name / "model.safetensors"))
    assert json.loads((tmp_path / "t4" / "config.json").read_text())["policy"]["train"]["mel_jitter_steps"] == 4
    assert any(not torch.equal(runs["t0"][k], runs["t4"][k]) for k in runs["t0"])  # other windows heard
    assert all(torch.equal(runs["p0"][k], runs["p4"][k]) for k in runs["p0"])  # no token: nothing drawn
    with pytest.raises(ConfigError, match="train.mel_jitter_steps=-1: expected >= 0"):
        PolicyTrainConfig(mel_jitter_steps=-1)


def test_diagnose_policy_cli_prints_both_checks_and_refuses_bad_input(
        state_run: Path, demoset: Path, tmp_path: Path) -> None:
    from tactilecli.policy.diagnostics import mel_reliance, position_follow

    token = tmp_path / "token"
    small = {"model": {**SMALL["model"], "use_vibro": True, "vibro_widths": (4, 8), "vibro_dim": 16},
             "train": {**SMALL["train"], "epochs": 1}}
    train_policy(demoset, token, context="oracle", obs="state", overrides=small)

    def cli(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "tactilecli.cli.main", "diagnose-policy", *args],
                              capture_output=True, text=True, timeout=600)

    res = cli(str(token), str(demoset), "--check", "mel", "--lags", "1,4", "--rows", "32", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout) == mel_reliance(token, demoset, lags=(1, 4), rows=32)
    assert "lag_4" in res.stderr and "joints" in res.stderr
    res = cli(str(state_run), str(demoset), "--check", "follow", "--segments", "2", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout) == position_follow(state_run, demoset, segments=2)
    assert "step   10: mean" in res.stderr
    for args, expected in (
            ((str(state_run), str(demoset), "--check", "mel"), "no vibrotactile token"),
            ((str(token), str(demoset), "--check", "mel", "--lags", "0,2"), "--lags '0,2': expected comma-separated"),
            ((str(token), str(demoset), "--check", "mel", "--lags", "a"), "--lags 'a': expected comma-separated"),
            ((str(state_run), str(demoset), "--check", "follow", "--axis", "w"), "expected one of x, y, z"),
            ((str(tmp_path / "missing"), str(demoset), "--check", "follow"), "missing")):
        bad = cli(*args)
        out = bad.stdout + bad.stderr
        assert bad.returncode == 1 and expected in out, out
        assert "Traceback" not in out and len(out.strip().splitlines()) == 1, out
