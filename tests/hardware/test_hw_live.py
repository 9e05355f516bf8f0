"""Live decoding: the causal top-K buffer gives the same embedding as top-K over the whole prefix."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from tactilecli.errors import ModelError
from tactilecli.evaluate.live import LiveDecoder
from tactilecli.features.normalizer import Normalizer
from tactilecli.labels import AXES, AXIS_CLASSES
from tactilecli.models.config import ModelConfig
from tactilecli.models.model import TactileRepModel
from tactilecli.train.checkpoint import LoadedRun

SR = 44100


def _run(k: int = 3) -> LoadedRun:
    torch.manual_seed(0)
    cfg = ModelConfig(n_mics=2, cnn_widths=(8, 16), d_token=16, d_hidden=16, d_obj=16, mlp_hidden=16, k=k, norm="batch")
    model = TactileRepModel(cfg).eval()
    norm = Normalizer.from_stats({"mel": {"mean": -40.0, "std": 20.0}, "wrench": {"mean": [0.0] * 6, "std": [1.0] * 6},
                                  "velocity": {"mean": [0.0] * 3, "std": [1.0] * 3}})
    anchors = {a: torch.nn.functional.normalize(torch.randn(len(AXIS_CLASSES[a]), 16), dim=-1) for a in AXES}
    return LoadedRun(Path("/tmp/none"), {}, model, norm, anchors)


def _stream(decoder: LiveDecoder, seconds: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    rng = np.random.default_rng(seed)
    t0 = 1_000_000_000
    n = int(seconds * SR) // 1024 * 1024
    audio = (rng.standard_normal((n, 2)) * 2000 * (1 + np.sin(np.arange(n) / 3000.0))[:, None]).astype(np.int16)
    ts = t0 + np.arange(0, int(seconds * 100) + 20) * 10_000_000
    wr = rng.standard_normal((ts.size, 6))
    ve = rng.standard_normal((ts.size, 3)) * 0.1
    decoder("/tactile/ep_event", t0, {"ep": "shake", "kind": "begin", "index": 1, "params": {}})
    j = 0
    for b in range(n // 1024):
        t_b = t0 + round(b * 1024 * 1e9 / SR)
        while j < ts.size and ts[j] <= t_b + 30_000_000:  # state runs a little ahead of audio
            decoder("/franka/ee_wrench", int(ts[j]), {"force": wr[j, :3], "torque": wr[j, 3:]})
            decoder("/franka/ee_velocity", int(ts[j]), {"linear": ve[j], "angular": (0.0, 0.0, 0.0)})
            j += 1
        decoder("/tactile/audio", t_b, audio[b * 1024 : (b + 1) * 1024])
    while j < ts.size:
        decoder("/franka/ee_wrench", int(ts[j]), {"force": wr[j, :3], "torque": wr[j, 3:]})
        decoder("/franka/ee_velocity", int(ts[j]), {"linear": ve[j], "angular": (0.0, 0.0, 0.0)})
        j += 1
    decoder._process()
    return audio, np.column_stack([ts, wr]), np.column_stack([ts, ve]), t0


@pytest.mark.slow
def test_buffer_equals_full_topk() -> None:
    run = _run(k=3)
    lines: list[str] = []
    dec = LiveDecoder(run, every_s=0.5, emit=lines.append)
    audio, wr, ve, t0 = _stream(dec, 2.2)
    n_win = dec.n_windows
    assert n_win == int((2.2 * SR // 1024 * 1024 - 22050) / (0.25 * SR)) + 1
    assert len(lines) >= 3 and "content=" in lines[0]
    # reference: every window at once, top-K over all tokens
    from tactilecli.dataset.windows import WindowConfig, plan_windows
    from tactilecli.features.logmel import logmel

    plan = plan_windows(audio.shape[0], SR, t0, WindowConfig())
    assert plan.n_windows == n_win
    mel = logmel(np.stack([audio[a : a + plan.n_audio].T for a in plan.audio_start]))
    wrr = np.stack([[np.interp(plan.vector_ns[k], wr[:, 0], wr[:, 1 + j]) for j in range(6)] for k in range(n_win)]).transpose(0, 2, 1)
    ver = np.stack([[np.interp(plan.vector_ns[k], ve[:, 0], ve[:, 1 + j]) for j in range(3)] for k in range(n_win)]).transpose(0, 2, 1)
    norm = run.norm
    batch = {
        "mel": torch.from_numpy(norm.standardize("mel", mel).astype(np.float32)),
        "wrench": torch.from_numpy(wrr.astype(np.float32)),
        "velocity": torch.from_numpy(ver.astype(np.float32)),
        "win_trial": torch.zeros(n_win, dtype=torch.long),
        "win_pos": torch.arange(n_win),
        "window_valid": torch.ones(1, n_win, dtype=torch.bool),
        "ep": torch.ones(1, n_win, dtype=torch.long),
    }
    with torch.no_grad():
        ref = run.model(batch).embedding[0]
    est = dec.finish()
    assert est is not None
    with torch.no_grad():
        h = dec._h
        valid = torch.ones(1, h.shape[1], dtype=torch.bool)
        feat, *_ = run.model._pool(h, valid, torch.ones(1, h.shape[1], dtype=torch.long), None)
        got = run.model._finish(feat)[0][0]
    assert h.shape[1] == 3
    torch.testing.assert_close(got, ref, atol=1e-4, rtol=1e-4)
    expect = {a: AXIS_CLASSES[a][int((ref @ run.anchors[a].T).argmax())] for a in AXES}
    assert est.pred == expect


def test_wrong_microphone_count_is_refused() -> None:
    dec = LiveDecoder(_run(), emit=lambda s: None)
    with pytest.raises(ModelError, match=r"trained on 2 microphone\(s\), the capture has 1"):
        dec("/tactile/audio", 0, np.zeros((1024, 1), dtype=np.int16))


def test_missing_run_folder(tmp_path) -> None:
    with pytest.raises(ModelError, match=r"no such run folder"):
        LiveDecoder(tmp_path / "nope")
