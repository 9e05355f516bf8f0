"""Training-step cost of the representation model on this machine, ours against the alternatives.

Ours (the ``cpu`` preset): narrow Cnn6-style encoder (16-32-64-128), every window encoded under
no-grad, the top-K re-encoded with grad. Alternatives timed in the same run: the same model with
every token encoded with grad (the paper's way), bf16 autocast, channels_last; and the paper's
Cnn6 (64-128-256-512) encoder forward. One batch of 8 trials x 100 EP windows (the small
benchmark's shape: 2 microphones, 64 x 69 log-mel). Prints one JSON document.

    .venv/bin/python benchmarks/bench_train.py [--windows 100] [--trials 8] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from contextlib import nullcontext

import torch

from tactilecli.labels import AXES, AXIS_CLASSES
from tactilecli.models import ModelConfig, TactileRepModel, triplet_loss
from tactilecli.train.config import resolve_config


def _batch(b: int, t: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    n = b * t
    return {
        "mel": torch.randn(n, 2, 64, 69, generator=g), "wrench": torch.randn(n, 50, 6, generator=g),
        "velocity": torch.randn(n, 50, 3, generator=g),
        "win_trial": torch.arange(b).repeat_interleave(t), "win_pos": torch.arange(t).repeat(b),
        "window_valid": torch.ones(b, t, dtype=torch.bool), "ep": (torch.arange(t) % 6).repeat(b, 1),
        "end_s": torch.zeros(b, t),
        "labels": torch.stack([torch.randint(0, len(AXIS_CLASSES[a]), (b,), generator=g) for a in AXES], 1),
    }


def _step_time(cfg: ModelConfig, batch: dict[str, torch.Tensor], repeats: int, *, amp: bool = False,
               channels_last: bool = False) -> float:
    torch.manual_seed(0)
    model = TactileRepModel(cfg).train()
    model.channels_last = channels_last
    anchors = {a: torch.nn.functional.normalize(torch.randn(len(AXIS_CLASSES[a]), cfg.d_obj), dim=1) for a in AXES}
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    ctx = torch.autocast("cpu", dtype=torch.bfloat16) if amp else nullcontext()
    times = []
    for i in range(repeats + 1):
        t0 = time.perf_counter()
        with ctx:
            out = model(batch, chunk=512)
        loss, _ = triplet_loss(out.embedding.float(), anchors, batch["labels"])
        opt.zero_grad()
        loss.backward()
        opt.step()
        if i:  # the first step warms up allocators and kernels
            times.append(time.perf_counter() - t0)
    return min(times)


def _forward_time(widths: tuple[int, ...], n: int, repeats: int) -> float:
    from tactilecli.models.encoders import Cnn6Encoder

    enc = Cnn6Encoder(n_mics=2, widths=widths, kernel=5, norm="batch", d_token=256).eval()
    x = torch.randn(n, 2, 64, 69)
    best = float("inf")
    with torch.no_grad():
        enc(x[:8])
        for _ in range(repeats):
            t0 = time.perf_counter()
            enc(x)
            best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--windows", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(os.cpu_count() or 1)
    batch = _batch(args.trials, args.windows)
    n = args.trials * args.windows
    # the CNN rows: the cpu preset's settings with the paper's three modalities and the CNN
    cnn_ov = {"model.modalities": ["vibro", "force", "velocity"], "model.vibro_encoder": "cnn"}
    cpu = resolve_config("cpu", cnn_ov).model
    full_grad = resolve_config("cpu", {**cnn_ov, "model.nograd_unselected": False}).model
    bands = resolve_config("cpu", None).model  # the cpu preset as shipped: vibro tokens, band-statistics encoder
    res = {
        "machine": {"cpus": os.cpu_count(), "torch": torch.__version__, "threads": torch.get_num_threads()},
        "batch": {"trials": args.trials, "windows_per_trial": args.windows, "windows": n},
        "step_s": {
            "ours_nograd_unselected_fp32": _step_time(cpu, batch, args.repeats),
            "alt_all_tokens_with_grad_fp32": _step_time(full_grad, batch, args.repeats),
            "alt_nograd_bf16_autocast": _step_time(cpu, batch, args.repeats, amp=True),
            "alt_nograd_channels_last": _step_time(cpu, batch, args.repeats, channels_last=True),
            "cpu_preset_bands_vibro_only": _step_time(bands, batch, args.repeats),
        },
        "encoder_forward_windows_per_s": {
            "cpu_preset_16_32_64_128": n / _forward_time((16, 32, 64, 128), n, args.repeats),
            "paper_cnn6_64_128_256_512": n / _forward_time((64, 128, 256, 512), n, args.repeats),
        },
    }
    s = res["step_s"]
    res["speedup_nograd_vs_all_grad"] = s["alt_all_tokens_with_grad_fp32"] / s["ours_nograd_unselected_fp32"]
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
