"""Tiny learnable dataset stores for the representation tests, written with ``write_store``.

Each trial's label drives its arrays: material -> which mel band is loud, fill -> overall mel
level, content -> a time modulation of the mel, rigidity -> the squeeze force. Windows cycle
through the six EPs with a transit window between EPs. Random, but learnable.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd

from tactilecli.dataset.store import write_store
from tactilecli.labels import AXES, AXIS_CLASSES, EP_ORDER

CONFIGS = [
    ("empty", "empty", "plastic", "rigid"),
    ("empty", "empty", "metal", "deformable"),
    ("granular", "half", "plastic", "rigid"),
    ("liquid", "full", "glass", "rigid"),
    ("solid", "full", "metal", "rigid"),
    ("liquid", "half", "plastic", "deformable"),
]


def make_dataset(
    out: Path,
    *,
    per_config: dict[str, int] | None = None,
    windows_per_ep: int = 3,
    n_mics: int = 2,
    seed: int = 0,
    mel_shape: tuple[int, int] = (64, 69),
) -> Path:
    """Write a store with splits train/seen/unseen (trials per configuration in ``per_config``)."""
    per_config = per_config or {"train": 4, "seen": 1, "unseen": 1}
    rng = np.random.default_rng(seed)
    n_mels, n_frames = mel_shape
    trials, windows, mels, wrenches, vels = [], [], [], [], []
    row = 0
    counter = itertools.count()
    for split, n in per_config.items():
        for cfg in CONFIGS:
            for _ in range(n):
                tid = f"{split}-{next(counter):03d}"
                lab = dict(zip(AXES, cfg))
                first = row
                t = 0.0
                for e_i, ep in enumerate(EP_ORDER):
                    for k in range(windows_per_ep + 1):
                        is_transit = k == windows_per_ep
                        m = rng.normal(-40, 3, (n_mics, n_mels, n_frames)).astype(np.float32)
                        band = AXIS_CLASSES["material"].index(lab["material"])
                        m[:, band * 16 : band * 16 + 12] += 12
                        m += 6 * AXIS_CLASSES["fill"].index(lab["fill"])
                        c = AXIS_CLASSES["content"].index(lab["content"])
                        m += 5 * np.sin(np.linspace(0, (c + 1) * np.pi, n_frames))[None, None, :]
                        w = rng.normal(0, 0.3, (50, 6)).astype(np.float32)
                        if ep.value == "squeeze":
                            w[:, 1] += 4.0 if lab["rigidity"] == "rigid" else 1.0
                        v = rng.normal(0, 0.05, (50, 3)).astype(np.float32)
                        v[:, 0] += 0.1 * e_i
                        mels.append(m)
                        wrenches.append(w)
                        vels.append(v)
                        windows.append({
                            "trial_id": tid, "window_index": row - first, "start_s": t, "end_s": t + 0.5,
                            "ep": "transit" if is_transit else ep.value,
                            "ep_index": -1 if is_transit else e_i, "valid": True,
                        })
                        t += 0.25
                        row += 1
                trials.append({
                    "trial_id": tid, "split": split, "source": f"{tid}.mcap", "sha256": "0" * 64,
                    "object_id": f"obj-{CONFIGS.index(cfg)}", **lab, "duration_s": t + 0.25,
                    "n_windows": row - first, "first_window": first,
                })
    mel = np.stack(mels)
    wrench = np.stack(wrenches)
    vel = np.stack(vels)
    stats = {
        "mel": {"mean": float(mel.mean()), "std": float(mel.std())},
        "wrench": {"mean": wrench.mean((0, 1)).tolist(), "std": wrench.std((0, 1)).tolist()},
        "velocity": {"mean": vel.mean((0, 1)).tolist(), "std": vel.std((0, 1)).tolist()},
    }
    return write_store(
        out, trials=pd.DataFrame(trials), windows=pd.DataFrame(windows),
        arrays={"mel": mel, "wrench": wrench, "velocity": vel}, stats=stats,
    )
