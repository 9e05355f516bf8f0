"""Benchmark the context-aware ACT policy: inference per action chunk and training throughput.

Ours, timed in this run:
- inference of the camera-free ``state`` preset (``--obs state``: joints, gripper width, TCP
  pose, object context; goal <= 5 ms per chunk of 32), beside the vision presets;
- inference: one ``predict_chunk`` (batch 1, chunk 64) of the ``default`` configuration (the
  speed goal: <= 20 ms) with a 384-d text context, two 96x96 cameras and the vibrotactile token;
- training: forward + backward + Adam step at batch 32, fp32 and bf16 autocast, for the
  ``lerobot-size`` configuration (dim 512, ff 3200, 4 encoder layers, one decoder layer, 4 CVAE
  encoder layers, ResNet18 layout, two 3x128x128 cameras, chunk 64) and for ``default``; and the
  whole training loop (data reading + augmentation + step) of ``train_policy`` on a synthetic
  demonstration set.

The alternative, LeRobot 0.6.1's ACT (same machine, 2 threads; issue 8's reference figures): it
is *not* re-measured here, because LeRobot needs torchvision, which does not import beside the
local torch; its figures are printed as given: 55-64 ms per chunk fp32 (about 90 ms with seven
decoder layers), a batch-32 training step of about 4.0 s fp32 and 2.1 s bf16, 51.6M parameters.

Prints one JSON document (``--out FILE`` also writes it). ``--quick`` uses fewer repetitions (for
a smoke run); ``--chunk-only`` times only the chunk inference of ``state`` beside ``cpu`` and
``default`` (seconds), and the ``state`` chunk of a model left in train mode (``predict_chunk``
then switches it to eval and back on every call: the cost the runner paid before).
``--mel-cnn`` times the vibrotactile token's log-mel CNN alone (``Cnn14Encoder``, the state
preset's widths on a 2 x 64 x 139 window): ours (channels-last input when training, oneDNN's
NHWC convolutions; the default layout at inference) beside the same weights on the default
NCHW layout throughout, a batch-1 forward (inference) and a batch-64 forward + backward
(training), with the multiply-accumulates per window.
``--ik`` times what a ``model.tcp_action`` rollout adds per executed action: the IK of the
predicted TCP pose seeded at the predicted joints (ours, ``tcp_ik``, at most 30 iterations),
beside a cold solve from the home posture as the scripted expert's free moves do (200
iterations), for predicted joints whose TCP is 0.5, 2 and 5 cm off the predicted pose; with the
residuals and the joint distance from the seed (the posture family kept or not).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

from tactilecli.policy.act.configuration import preset_config
from tactilecli.policy.act.modeling import ContextACT

LEROBOT_REFERENCE = {
    "source": "issue 8 (LeRobot 0.6.1 ACT measured on this machine, 2 threads; not re-measured in this run)",
    "n_parameters": 51_600_000,
    "chunk_ms_fp32": [55, 64],
    "chunk_ms_fp32_seven_decoder_layers": 90,
    "train_step_s_batch32": {"fp32": 4.0, "bf16": 2.1},
    "train_samples_per_s": {"fp32": round(32 / 4.0, 2), "bf16": round(32 / 2.1, 2)},
}


def _batch(cfg, b: int, *, train: bool) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    h, w = cfg.image_size
    out = {
        "qpos": torch.rand(b, 8, generator=g) * 2 - 1,
        "ext": torch.rand(b, 3, h, w, generator=g),
        "wrist": torch.rand(b, 3, h, w, generator=g),
        "mel": torch.randn(b, cfg.n_mics, cfg.mel_bins, cfg.mel_frames, generator=g),
        "object_xyz": torch.rand(b, 3, generator=g) * 2 - 1,
        "context": torch.randn(b, cfg.context_dim, generator=g),
        "tcp": torch.rand(b, cfg.tcp_dim, generator=g) * 2 - 1,
    }
    if cfg.obs == "state":  # no cameras; the object seen from the hand (model.relative_position)
        del out["ext"], out["wrist"]
        out["object_rel"] = torch.rand(b, 3, generator=g) * 2 - 1
    if train:
        out["action"] = torch.rand(b, cfg.chunk_size, 8, generator=g) * 2 - 1
        out["action_is_pad"] = torch.zeros(b, cfg.chunk_size, dtype=torch.bool)
    return out


def _params(model: torch.nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def bench_inference(preset: str, reps: int, *, image: int, context_dim: int = 384, switching: bool = False,
                    **model_kw) -> dict:
    """``switching``: the model is left in train mode, so that every ``predict_chunk`` switches it
    to eval and back (walking every submodule twice), as every call did before the runner's model
    stayed in eval mode."""
    data = {"context_dim": context_dim, "image_size": (image, image), **model_kw}
    cfg = preset_config(preset, context="text", data=data).model
    model = ContextACT(cfg).train() if switching else ContextACT(cfg).eval()
    batch = _batch(cfg, 1, train=False)
    for _ in range(3):
        model.predict_chunk(batch)
    times, cpu = [], []
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        model.predict_chunk(batch)
        times.append((time.perf_counter() - t0) * 1000)
        cpu.append((time.process_time() - c0) * 1000)
    times.sort()
    return {"preset": preset, "obs": cfg.obs, "image": [image, image] if cfg.obs == "vision" else None,
            "vibro": cfg.use_vibro, "n_parameters": _params(model),
            "n_decoder_layers": cfg.n_decoder_layers, "chunk_size": cfg.chunk_size,
            "wall_ms_median": round(statistics.median(times), 2), "wall_ms_min": round(times[0], 2),
            "cpu_ms_median": round(statistics.median(cpu), 2), "reps": reps}


def bench_train_step(preset: str, steps: int, *, image: int, bf16: bool, batch_size: int = 32) -> dict:
    cfg = preset_config(preset, context="text", data={"context_dim": 384, "image_size": (image, image)}).model
    torch.manual_seed(0)
    model = ContextACT(cfg).train()
    opt = torch.optim.Adam(model.parameters(), lr=4e-4, weight_decay=1e-4)
    batch = _batch(cfg, batch_size, train=True)

    def step() -> None:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss, _ = model(batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    step()  # warm-up
    times, cpu = [], []
    for _ in range(steps):
        t0, c0 = time.perf_counter(), time.process_time()
        step()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    med, cpu_med = statistics.median(times), statistics.median(cpu)
    threads = torch.get_num_threads()
    return {"preset": preset, "image": [image, image], "batch_size": batch_size, "bf16": bf16,
            "n_parameters": _params(model), "wall_s_median": round(med, 3), "wall_s_min": round(min(times), 3),
            "cpu_s_median": round(cpu_med, 3), "samples_per_s_wall": round(batch_size / med, 2),
            "samples_per_s_cpu_bound": round(batch_size / (cpu_med / threads), 2), "steps": steps}


def bench_train_loop(epochs: int) -> dict:
    """samples/s of the whole train_policy loop (data, augmentation, step) on a synthetic demo set."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tactilecli.policy import train_policy
    from tests.policy.conftest import write_demoset

    with tempfile.TemporaryDirectory() as tmp:
        ds = write_demoset(Path(tmp) / "demos", episodes=6, steps=60, idle=10, size=96)
        m = train_policy(ds, Path(tmp) / "run", context="none", preset="cpu",
                         overrides={"train": {"epochs": epochs, "max_steps_per_epoch": 6}})
    rates = [e["samples_per_s"] for e in m["epochs"]]
    return {"preset": "cpu", "image": [96, 96], "batch_size": 32, "n_parameters": m["n_parameters"],
            "samples_per_s_per_epoch": rates, "samples_per_s_median": round(statistics.median(rates), 2)}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    p.add_argument("--chunk-only", action="store_true",
                   help="only the chunk inference of --obs state beside the vision presets (seconds)")
    p.add_argument("--mel-cnn", action="store_true",
                   help="only the vibrotactile token's CNN: channels-last (ours) against NCHW, inference and training")
    p.add_argument("--ik", action="store_true",
                   help="only the IK a model.tcp_action rollout runs per action: warm-seeded (ours) against cold")
    p.add_argument("--out", type=Path, default=None, help="also write the JSON document to this file")
    p.add_argument("--threads", type=int, default=2,
                   help="torch threads (2: as LeRobot's reference figures; 1: process CPU time is the compute; with 2 on a busy machine "
                        "OpenMP spin-waits inflate it)")
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    reps, steps = (10, 1) if a.quick else (25, 4)
    t0 = time.time()
    if a.mel_cnn:
        doc = _mel_cnn(reps * 4)
        doc["time_s"] = round(time.time() - t0, 1)
        _emit(doc, a.out)
        return
    if a.ik:
        doc = _ik(reps * 8)
        doc["time_s"] = round(time.time() - t0, 1)
        _emit(doc, a.out)
        return
    if a.chunk_only:
        doc = _chunk_only(reps * 4)
        doc["time_s"] = round(time.time() - t0, 1)
        _emit(doc, a.out)
        return
    doc = {
        "benchmark": "policy",
        "machine": {"cpu": platform.processor() or platform.machine(), "threads": torch.get_num_threads(),
                    "loadavg_start": list(os.getloadavg()), "torch": torch.__version__},
        "inference": {
            "state": bench_inference("state", reps * 4, image=96),
            "state_vibro": bench_inference("state", reps, image=96, use_vibro=True),
            "default": bench_inference("default", reps, image=96),
            "cpu": bench_inference("cpu", reps, image=96),
            "lerobot_size": bench_inference("lerobot-size", max(3, reps // 3), image=128),
        },
        "training_step": {
            "lerobot_size_fp32": bench_train_step("lerobot-size", steps, image=128, bf16=False),
            "lerobot_size_bf16": bench_train_step("lerobot-size", steps, image=128, bf16=True),
            "default_fp32": bench_train_step("default", steps, image=96, bf16=False),
            "state_fp32_batch64": bench_train_step("state", steps, image=96, bf16=False, batch_size=64),
        },
        "training_loop": bench_train_loop(2),
        "alternative_lerobot_act": LEROBOT_REFERENCE,
    }
    doc["machine"]["loadavg_end"] = list(os.getloadavg())
    ours = doc["training_step"]
    inf = doc["inference"]["default"]
    doc["comparison"] = {
        "note": ("wall figures depend on what else the shared 2-core machine runs (see loadavg); with one "
                 "thread, cpu figures (process CPU time) are the compute and do not; "
                 "*_cpu_bound = batch / (cpu_s / threads): the rate on an otherwise idle machine"),
        "chunk_ms_default": {"wall_min": inf["wall_ms_min"], "wall_median": inf["wall_ms_median"],
                             "cpu_median": inf["cpu_ms_median"], "goal": 20},
        "train_samples_per_s_lerobot_size": {
            "ours_fp32": {"wall": ours["lerobot_size_fp32"]["samples_per_s_wall"],
                          "cpu_bound": ours["lerobot_size_fp32"]["samples_per_s_cpu_bound"]},
            "ours_bf16": {"wall": ours["lerobot_size_bf16"]["samples_per_s_wall"],
                          "cpu_bound": ours["lerobot_size_bf16"]["samples_per_s_cpu_bound"]},
            "lerobot_reference": LEROBOT_REFERENCE["train_samples_per_s"],
        },
    }
    st = doc["inference"]["state"]
    doc["comparison"]["chunk_ms_state"] = {"wall_min": st["wall_ms_min"], "wall_median": st["wall_ms_median"],
                                           "cpu_median": st["cpu_ms_median"], "goal": 5}
    doc["time_s"] = round(time.time() - t0, 1)
    _emit(doc, a.out)


def bench_tcp(reps: int) -> dict:
    """The runner's forward kinematics of one state (ms): ours (one MjData per thread) beside a
    fresh MjData per call (what it did before)."""
    import mujoco
    import numpy as np

    from tactilecli.scenes import kinematics

    q = np.zeros((1, 8))

    def fresh() -> None:
        model, adr, site = kinematics._arm()
        data = mujoco.MjData(model)
        data.qpos[adr] = q[0, :7]
        mujoco.mj_kinematics(model, data)

    out = {}
    for name, fn in (("ours", lambda: kinematics.tcp_features(q)), ("fresh_mjdata", fresh)):
        fn()
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            times.append((time.perf_counter() - t0) * 1000)
        out[name] = {"wall_ms_median": round(statistics.median(times), 3), "wall_ms_min": round(min(times), 3)}
    return out


def _ik(reps: int) -> dict:
    """IK per executed action of a ``tcp_action`` rollout: warm (ours) against cold."""
    import numpy as np

    from tactilecli.scenes.build import HOME_Q
    from tactilecli.scenes.kinematics import rotation_from_columns, tcp_features, tcp_ik

    rng = np.random.default_rng(0)
    # grasp-like postures: home turned and bent a little (the hand over the table, pointing down)
    qs = np.asarray(HOME_Q)[None] + rng.uniform(-0.3, 0.3, (reps, 7)) * np.array([2, 1, 1, 1, 0.5, 1, 1])
    poses = tcp_features(qs)
    out: dict = {}
    for off_cm in (0.5, 2.0, 5.0):
        rows = {}
        for name, seed_of, iters in (("ours_warm_seed", lambda q: q, 30),
                                      ("cold_from_home", lambda q: np.asarray(HOME_Q), 200)):
            times, errs, moved = [], [], []
            for k in range(reps):
                d = rng.normal(size=3)
                goal = poses[k, :3] + d / np.linalg.norm(d) * off_cm / 100
                rot = rotation_from_columns(poses[k, 3:])
                t0 = time.perf_counter()
                q, e = tcp_ik(goal, rot, seed_of(qs[k]), iters=iters)
                times.append((time.perf_counter() - t0) * 1000)
                errs.append(e * 1000)
                moved.append(float(np.abs(q - qs[k]).max()))
            rows[name] = {"wall_ms_median": round(statistics.median(times), 3), "wall_ms_max": round(max(times), 3),
                          "error_mm_median": round(statistics.median(errs), 3), "error_mm_max": round(max(errs), 3),
                          "joint_change_rad_max": round(max(moved), 3)}
        rows["speedup_median"] = round(rows["cold_from_home"]["wall_ms_median"]
                                       / max(rows["ours_warm_seed"]["wall_ms_median"], 1e-6), 1)
        out[f"offset_{off_cm}cm"] = rows
    return {"benchmark": "policy-tcp-ik", "reps": reps,
            "machine": {"cpu": platform.processor() or platform.machine(), "loadavg": list(os.getloadavg())},
            "ik": out}


def _chunk_only(reps: int) -> dict:
    """Chunk inference of the ``state`` preset (ours) beside the vision presets, one run."""
    doc = {
        "benchmark": "policy-chunk",
        "machine": {"cpu": platform.processor() or platform.machine(), "threads": torch.get_num_threads(),
                    "loadavg_start": list(os.getloadavg()), "torch": torch.__version__},
        "inference": {
            "state": bench_inference("state", reps, image=96),
            "state_switching_modes": bench_inference("state", reps, image=96, switching=True),
            "state_vibro": bench_inference("state", max(10, reps // 4), image=96, use_vibro=True),
            "cpu": bench_inference("cpu", max(10, reps // 4), image=96),
            "default": bench_inference("default", max(10, reps // 4), image=96),
        },
    }
    doc["tcp_features"] = bench_tcp(reps)
    doc["machine"]["loadavg_end"] = list(os.getloadavg())
    st = doc["inference"]["state"]
    doc["comparison"] = {
        "chunk_ms_state": {"wall_min": st["wall_ms_min"], "wall_median": st["wall_ms_median"],
                           "cpu_median": st["cpu_ms_median"], "goal": 5},
        "speedup_vs_switching_modes_cpu_median": round(
            doc["inference"]["state_switching_modes"]["cpu_ms_median"] / max(st["cpu_ms_median"], 1e-6), 2),
        "speedup_vs_cpu_preset_cpu_median": round(doc["inference"]["cpu"]["cpu_ms_median"] / max(st["cpu_ms_median"], 1e-6), 1),
        "speedup_vs_default_cpu_median": round(doc["inference"]["default"]["cpu_ms_median"] / max(st["cpu_ms_median"], 1e-6), 1),
    }
    return doc


def _conv_macs(enc: torch.nn.Module, shape: tuple[int, ...]) -> int:
    """Multiply-accumulates of every convolution of ``enc`` for one input of ``shape``."""
    macs = 0

    def hook(m: torch.nn.Module, _inp: object, out: torch.Tensor) -> None:
        nonlocal macs
        assert isinstance(m, torch.nn.Conv2d)
        macs += out[0].numel() * (m.in_channels // m.groups) * m.kernel_size[0] * m.kernel_size[1]

    handles = [m.register_forward_hook(hook) for m in enc.modules() if isinstance(m, torch.nn.Conv2d)]
    with torch.inference_mode():
        enc(torch.zeros(1, *shape))
    for h in handles:
        h.remove()
    return macs


def _mel_cnn(reps: int) -> dict:
    """The token's CNN alone: ours (channels-last input when training) against NCHW, same weights."""
    from tactilecli.policy.act.backbone import Cnn14Encoder

    cfg = preset_config("state", context="text", data={"context_dim": 384}).model
    shape = (cfg.n_mics, cfg.mel_bins, cfg.mel_frames)
    torch.manual_seed(0)
    enc = Cnn14Encoder(cfg.n_mics, cfg.vibro_widths, cfg.vibro_dim)

    def nchw(mel: torch.Tensor) -> torch.Tensor:  # the forward before channels-last, step by step
        x = enc.blocks(enc.bn0(mel.contiguous())).mean(dim=2)
        return torch.relu(enc.fc(x.amax(dim=2) + x.mean(dim=2)))

    def timed(fn, n: int) -> dict:
        for _ in range(max(2, n // 10)):
            fn()
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            fn()
            times.append((time.perf_counter() - t0) * 1000)
        times.sort()
        return {"wall_ms_median": round(statistics.median(times), 3), "wall_ms_min": round(times[0], 3), "reps": n}

    one = torch.randn(1, *shape)
    batch = torch.randn(64, *shape)
    enc.eval()
    with torch.inference_mode():
        assert torch.allclose(enc(one), nchw(one), atol=1e-5)
        infer = {"ours": timed(lambda: enc(one), reps * 10)}
        infer["nchw"] = timed(lambda: nchw(one), reps * 10)
    enc.train()

    def step(fn) -> None:
        enc.zero_grad(set_to_none=True)
        fn(batch).sum().backward()

    train = {"ours": timed(lambda: step(enc), max(4, reps // 5))}
    train["nchw"] = timed(lambda: step(nchw), max(4, reps // 5))
    macs = _conv_macs(enc.eval(), shape)
    best = infer["ours"]["wall_ms_min"]
    return {
        "benchmark": "policy-mel-cnn",
        "machine": {"cpu": platform.processor() or platform.machine(), "threads": torch.get_num_threads(),
                    "loadavg_start": list(os.getloadavg()), "torch": torch.__version__},
        "window": list(shape), "widths": list(cfg.vibro_widths), "conv_macs_per_window": macs,
        "inference_batch1": infer, "train_step_batch64": train,
        "comparison": {
            "inference_speedup_median": round(infer["nchw"]["wall_ms_median"] / infer["ours"]["wall_ms_median"], 2),
            "train_speedup_median": round(train["nchw"]["wall_ms_median"] / train["ours"]["wall_ms_median"], 2),
            "inference_gflops_at_min": round(2 * macs / (best * 1e6), 1),
        },
    }


def _emit(doc: dict, out: Path | None) -> None:
    text = json.dumps(doc, indent=2)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + ".partial")
        tmp.write_text(text + "\n")
        tmp.replace(out)
    print(text)


if __name__ == "__main__":
    main()
