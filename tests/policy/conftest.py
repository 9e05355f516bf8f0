"""Inputs for the policy tests, built in tmp_path with the documented layouts.

``write_demoset`` writes a demonstration dataset (docs/architecture.md, "Demonstration
dataset") whose actions are learnable: each segment moves the joints from a start pose toward a
target that depends on the object's properties (so the context matters), and the external
camera shows a patch whose colour follows the content. ``write_rep_run`` writes the parts of a
representation run the policy reads: config.json, anchors.safetensors, embed/train.parquet.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from safetensors.numpy import save_file

from tactilecli.labels import AXES, AXIS_CLASSES

OBJECTS = [
    {"object_id": "bottle_a", "content": "liquid", "fill": "full", "material": "plastic", "rigidity": "deformable"},
    {"object_id": "can_b", "content": "empty", "fill": "empty", "material": "metal", "rigidity": "rigid"},
    {"object_id": "jar_c", "content": "granular", "fill": "half", "material": "glass", "rigidity": "rigid"},
]
STRATEGY = {"bottle_a": "side_grasp_pour", "can_b": "top_grasp_recycle", "jar_c": "top_grasp_shelf"}


def target_for(labels: dict[str, str]) -> np.ndarray:
    """The joint target the synthetic expert moves to for an object with these labels."""
    t = np.zeros(8, np.float32)
    t[0] = 0.6 * (AXIS_CLASSES["content"].index(labels["content"]) - 1.5)
    t[1] = 0.5 * (AXIS_CLASSES["rigidity"].index(labels["rigidity"]) - 0.5)
    t[7] = 0.02 + 0.02 * AXIS_CLASSES["fill"].index(labels["fill"])
    return t


def write_demoset(root: Path, *, episodes: int = 6, steps: int = 40, idle: int = 8, size: int = 48,
                  n_mics: int = 2, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True)
    qpos, action, ext, wrist, mel, rows = [], [], [], [], [], []
    first = 0
    for ep in range(episodes):
        for k, obj in enumerate(OBJECTS):
            xyz = np.array([0.4 + 0.1 * k, -0.2 + 0.2 * k, 0.05], np.float32) + rng.normal(0, 0.01, 3).astype(np.float32)
            target = target_for(obj)
            # an episode is continuous: the next object's segment starts where the last one ended
            start = rng.normal(0, 0.05, 8).astype(np.float32) if k == 0 else qpos[-1][-1].copy()
            n = steps + idle
            alpha = np.minimum(np.arange(n) / steps, 1.0)[:, None].astype(np.float32)
            q = start + alpha * (target - start)
            a = np.concatenate([q[1:], q[-1:]], axis=0)  # command the next pose; idle at the end
            qpos.append(q)
            action.append(a)
            img = np.full((n, size, size, 3), 40, np.uint8)
            c = AXIS_CLASSES["content"].index(obj["content"])
            img[:, 10:30, 10 + 5 * k:30 + 5 * k, c % 3] = 200
            ext.append(img)
            wrist.append(np.clip(img.astype(np.int16) + 20, 0, 255).astype(np.uint8))
            mel.append((rng.normal(-40, 5, (n, n_mics, 64, 139))).astype(np.float32))
            rows.append({"segment_id": f"ep{ep:02d}-{obj['object_id']}", "episode_id": f"ep{ep:02d}", "task": "rearrange",
                         "split": "train", "strategy": STRATEGY[obj["object_id"]], **obj,
                         "object_x": float(xyz[0]), "object_y": float(xyz[1]), "object_z": float(xyz[2]),
                         "n_steps": n, "first_step": first, "exploration": f"explore/{obj['object_id']}.mcap",
                         "expert_success": True})
            first += n
    arrays = {"qpos": np.concatenate(qpos), "action": np.concatenate(action), "ext": np.concatenate(ext),
              "wrist": np.concatenate(wrist), "mel": np.concatenate(mel)}
    for name, arr in arrays.items():
        np.save(root / f"{name}.npy", arr)
    pd.DataFrame(rows).to_parquet(root / "segments.parquet")
    (root / "stats.json").write_text(json.dumps({}))
    (root / "manifest.json").write_text(json.dumps({
        "format": "tactilecli-demos", "version": 1, "tasks": ["rearrange"], "n_segments": len(rows),
        "n_steps": first, "rate_hz": 15, "image_size": [size, size], "n_mics": n_mics,
        "arrays": {k: {"shape": list(v.shape), "dtype": str(v.dtype)} for k, v in arrays.items()}, "sources": [],
    }))
    return root


def write_rep_run(root: Path, *, dim: int = 16, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True)
    (root / "config.json").write_text(json.dumps({"kind": "train-rep", "favoured_eps": ["squeeze", "shake"]}))
    anchors = {}
    for axis in AXES:
        a = rng.normal(size=(len(AXIS_CLASSES[axis]), dim)).astype(np.float32)
        anchors[axis] = a / np.linalg.norm(a, axis=1, keepdims=True)
    save_file(anchors, str(root / "anchors.safetensors"))
    (root / "embed").mkdir()
    rows = []
    for obj in OBJECTS:
        base = np.mean([anchors[ax][AXIS_CLASSES[ax].index(obj[ax])] for ax in AXES], axis=0)
        for t in range(3):
            rows.append({"trial_id": f"{obj['object_id']}-{t}", **{ax: obj[ax] for ax in AXES},
                         "embedding": (base + rng.normal(0, 0.05, dim)).astype(np.float32).tolist()})
    pd.DataFrame(rows).to_parquet(root / "embed" / "train.parquet")
    return root


@pytest.fixture(scope="session")
def demoset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_demoset(tmp_path_factory.mktemp("demos") / "demoset")


@pytest.fixture(scope="session")
def rep_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_rep_run(tmp_path_factory.mktemp("rep") / "rep")


#: Overrides that make a run take seconds on 2 cores.
TINY = {
    "model": {"dim": 32, "n_heads": 2, "ff_dim": 64, "n_encoder_layers": 1, "n_decoder_layers": 2,
              "n_vae_encoder_layers": 1, "backbone_widths": (8, 8, 16, 16), "backbone_stem": 8,
              "vibro_widths": (4, 8), "vibro_dim": 16, "chunk_size": 16, "n_action_steps": 8,
              "n_object_tokens": 2, "n_wrist_tokens": 8},
    "train": {"epochs": 2, "batch_size": 8, "max_steps_per_epoch": 4},
}


@pytest.fixture(autouse=True, scope="session")
def _one_thread() -> None:
    # the machine is shared by many jobs: one intra-op thread avoids oversubscription
    import torch

    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def oracle_run(tmp_path_factory: pytest.TempPathFactory, demoset: Path) -> Path:
    """A small trained oracle-context run (text anchors from the real MiniLM model)."""
    from tactilecli.policy import train_policy

    run = tmp_path_factory.mktemp("runs") / "oracle"
    train_policy(demoset, run, context="oracle", overrides=TINY)
    return run
