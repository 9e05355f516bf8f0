"""Training the context-aware ACT policy from demonstrations (Appendix E).

``train_policy(dataset, out, *, context, rep, preset, seed, overrides, resume, on_progress)``:
80/20 split by episode, batch 32, Adam (lr 4e-4, weight decay 1e-4), 50 epochs (preset
``default``), inputs scaled to [-1, 1], images to [0, 1], the augmentations of
:mod:`tactilecli.policy.act.processing`. After every epoch the run writes
``checkpoints/last.*``; ``resume=True`` continues from there. Each epoch draws its shuffling,
augmentation, context sampling and dropout from generators seeded by ``(seed, epoch)``, so a
resumed run reproduces the uninterrupted one.

Distributed: launched by ``torchrun --nproc-per-node N -m tactilecli.policy.train ...`` (or
any launcher that sets ``WORLD_SIZE``/``RANK``), each rank trains on its share of every batch
under ``DistributedDataParallel`` (gloo on CPU, nccl on CUDA); rank 0 writes the files.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tactilecli.config import apply_overrides, coerce, flatten_overrides
from tactilecli.errors import ConfigError, ModelError
from tactilecli.features.normalizer import Normalizer
from tactilecli.jsonio import read_json, write_json
from tactilecli.policy.act.configuration import ContextKind, PolicyConfig, preset_config, resolve_obs
from tactilecli.policy.act.keys import ACTION, ACTION_IS_PAD, OBJECT_XYZ, QPOS, SEGMENT, TCP
from tactilecli.policy.act.modeling import ContextACT
from tactilecli.policy.act.processing import augment_batch, make_batch
from tactilecli.policy.checkpoint import (
    load_anchors,
    load_checkpoint,
    save_anchors,
    save_checkpoint,
    save_weights,
)
from tactilecli.policy.context import ContextProvider, make_provider
from tactilecli.policy.data import DemoSampler, DemoSet, action_layout, open_demos, split_segments
from tactilecli.progress import ProgressFn
from tactilecli.train.distributed import Dist

__all__ = ["train_policy"]


def _fit_normalizer(demos: DemoSet, sampler: DemoSampler, seg_ids: np.ndarray, seed: int) -> Normalizer:
    steps = sampler.steps
    rng = np.random.default_rng(seed)
    mel_rows = np.sort(rng.choice(steps, size=min(256, len(steps)), replace=False))
    arrays = {QPOS: np.asarray(demos.qpos[steps]), ACTION: sampler.actions(steps, sampler.owner),
              OBJECT_XYZ: demos.object_xyz()[seg_ids]}
    if demos.tcp is not None:
        arrays[TCP] = np.asarray(demos.tcp[steps])
    return Normalizer.fit(arrays, np.asarray(demos.mel[mel_rows]))


def lr_at(tcfg: Any, step: int, total: int) -> float:
    """Learning rate at optimiser step ``step`` of ``total``: constant, or cosine decay from
    ``lr`` to ``lr_min_fraction * lr`` over the run."""
    if tcfg.lr_schedule == "constant" or total <= 1:
        return float(tcfg.lr)
    frac = min(max(step / (total - 1), 0.0), 1.0)
    low = tcfg.lr * tcfg.lr_min_fraction
    return float(low + 0.5 * (tcfg.lr - low) * (1.0 + np.cos(np.pi * frac)))


def _prepare_out(out: Path, resume: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    if resume:
        if not (out / "config.json").is_file():
            raise ModelError(f"--resume: {out} holds no policy run (config.json missing): run without --resume first")
        return
    if out.exists() and any(out.iterdir()):
        raise ConfigError(f"--out {out}: folder exists and is not empty: expected a new folder (or --resume)")
    out.mkdir(parents=True, exist_ok=True)


def _validate(model: ContextACT, sampler: DemoSampler, provider: ContextProvider, demos: DemoSet,
              norm: Normalizer, cfg: PolicyConfig, device: torch.device) -> dict[str, float] | None:
    """Open-loop error of the prior-mean prediction over up to 8 validation batches.

    ``val_l1``: mean L1 in scaled units (the training loss's term); ``val_joint_rad`` and
    ``val_gripper_mm``: the same errors in physical units, over the whole chunk and over the
    part a rollout executes (``*_exec``: the first ``n_action_steps``); with ``model.tcp_action``
    also ``val_tcp_mm``, the error of the predicted TCP position (over the whole chunk).
    """
    if len(sampler) == 0:
        return None
    rng = np.random.default_rng(cfg.seed)
    rows = np.sort(rng.choice(len(sampler), size=min(len(sampler), 8 * cfg.train.batch_size), replace=False))
    xyz_all = demos.object_xyz()
    half = torch.from_numpy(norm.half_range(ACTION))
    n_exec = cfg.model.n_action_steps
    err_sum = torch.zeros(2, half.shape[0], dtype=torch.float64)  # [whole chunk, executed part] x dim
    cnt = torch.zeros(2, dtype=torch.float64)
    model.eval()
    with torch.no_grad():
        for i in range(0, len(rows), cfg.train.batch_size):
            raw = sampler.gather(rows[i:i + cfg.train.batch_size])
            ctx = np.stack([provider.training(demos.labels(s), rng) for s in raw[SEGMENT]])
            batch = make_batch(raw, ctx, xyz_all[raw[SEGMENT]], norm, device)
            pred = model.predict_chunk(batch)
            keep = (~batch[ACTION_IS_PAD]).unsqueeze(-1).to(torch.float64).cpu()
            err = (pred - batch[ACTION]).abs().to(torch.float64).cpu() * keep
            err_sum[0] += err.sum(dim=(0, 1))
            err_sum[1] += err[:, :n_exec].sum(dim=(0, 1))
            cnt[0] += keep.sum()
            cnt[1] += keep[:, :n_exec].sum()
    model.train()
    mean = err_sum / cnt.clamp(min=1.0).unsqueeze(-1)  # scaled units, per dim
    phys = mean * half.to(torch.float64)
    doc = {"val_l1": float(mean[0].mean()),
           "val_joint_rad": float(phys[0, :7].mean()), "val_gripper_mm": float(phys[0, 7] * 1000),
           "val_joint_rad_exec": float(phys[1, :7].mean()), "val_gripper_mm_exec": float(phys[1, 7] * 1000)}
    if cfg.model.tcp_action:
        doc["val_tcp_mm"] = float(phys[0, 8:11].mean() * 1000)
    return doc


def train_policy(
    dataset: str | Path,
    out: str | Path,
    *,
    context: ContextKind | str,
    rep: str | Path | None = None,
    preset: str = "cpu",
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
    resume: bool = False,
    on_progress: ProgressFn | None = None,
    obs: str | None = None,
) -> dict[str, Any]:
    """Train a policy run into ``out``; returns the metrics document (also RUN/metrics.json).

    ``obs`` (``vision`` | ``state``, optional) is ``--obs``: see :func:`resolve_obs`."""
    preset, overrides = resolve_obs(preset, obs, overrides)
    dist = Dist()
    dist.start()
    out = Path(out)
    demos = open_demos(dataset)
    if dist.main:
        _prepare_out(out, resume)
    dist.barrier()
    if resume:
        saved = read_json(out / "config.json", error=ModelError)
        cfg = PolicyConfig.from_dict(saved["policy"], source=str(out / "config.json"))
        rep = saved.get("rep")
        if (out / "model.safetensors").is_file():
            return read_json(out / "metrics.json", error=ModelError)
        provider = make_provider(cfg.context, rep, anchors=load_anchors(out))
        apply_overrides(PolicyConfig, {}, overrides)  # the names are checked; only train.epochs applies
        epochs = overrides.get("train.epochs")
        if epochs is not None:
            cfg.train.epochs = coerce("train.epochs", epochs, int)
    else:
        try:
            kind = ContextKind(context)
        except ValueError:
            raise ConfigError(f"--context {context!r}: expected one of {'|'.join(k.value for k in ContextKind)}") from None
        provider = make_provider(kind, rep)
        h, w = demos.image_size
        cfg = preset_config(preset, context=kind, seed=seed, overrides=overrides, data={
            "image_size": (h, w), "n_mics": demos.n_mics, "mel_bins": int(demos.mel.shape[2]),
            "mel_frames": int(demos.mel.shape[3]), "context_dim": provider.dim,
        })
    if provider.dim != cfg.model.context_dim:
        raise ModelError(f"--rep {rep}: context width {provider.dim} differs from the run's {cfg.model.context_dim}")
    tcfg = cfg.train
    train_ids, val_ids = split_segments(demos, tcfg.val_fraction, cfg.seed, include_failed=tcfg.include_failed)
    if not len(train_ids):
        raise ModelError(f"{demos.path}: no successful demonstration segment to train on "
                         "(every segment has expert_success false; --set train.include_failed=true uses them)")
    chunk = cfg.model.chunk_size
    vision = cfg.model.obs == "vision"
    if not vision:
        demos.with_tcp()
    frame = action_layout(cfg.model)
    train_s = DemoSampler(demos, train_ids, chunk, images=vision, mel=cfg.model.use_vibro, **frame)
    val_s = DemoSampler(demos, val_ids, chunk, images=vision, mel=cfg.model.use_vibro, **frame)
    if len(train_s) < tcfg.batch_size:
        raise ModelError(
            f"{demos.path}: {len(train_s)} training steps: expected at least one batch of --batch-size {tcfg.batch_size}"
        )
    norm = _fit_normalizer(demos, train_s, train_ids, cfg.seed)
    missing = provider.missing_matches([demos.labels(i) for i in train_ids])
    if not resume and dist.main:
        write_json(out / "config.json", {
            "kind": "policy", "policy": cfg.to_dict(), "normalizer": norm.to_dict(),
            "dataset": str(Path(dataset).resolve()), "rep": str(Path(rep).resolve()) if rep else None,
            "tasks": demos.manifest.get("tasks"),
            "split": {"train_segments": demos.segments.loc[train_ids, "segment_id"].astype(str).tolist(),
                      "val_segments": demos.segments.loc[val_ids, "segment_id"].astype(str).tolist()},
            "context_unmatched_labels": [list(k) for k in missing],
            "max_segment_steps": int(demos.segments.loc[np.r_[train_ids, val_ids], "n_steps"].max()),
            # the pose a segment ends in (its idle steps): the median last action of the training segments
            "idle_action": np.median(np.asarray(demos.action[(demos.segments["first_step"] + demos.segments["n_steps"] - 1)
                                                             .to_numpy()[train_ids]]), axis=0).round(5).tolist(),
        })
        if provider.anchors is not None:
            save_anchors(out, provider.anchors)
    torch.manual_seed(cfg.seed)
    model = ContextACT(cfg.model).to(dist.device)
    optim = torch.optim.Adam(model.parameters(), lr=tcfg.lr, weight_decay=tcfg.weight_decay)
    start = 0
    history: list[dict[str, Any]] = []
    if resume and (out / "checkpoints" / "last.safetensors").is_file():
        last, history = load_checkpoint(out, model, optim)
        start = last + 1
    net: torch.nn.Module = model
    if dist.enabled:
        net = torch.nn.parallel.DistributedDataParallel(model)
    steps_per_epoch = len(train_s) // tcfg.batch_size
    if tcfg.max_steps_per_epoch:
        steps_per_epoch = min(steps_per_epoch, tcfg.max_steps_per_epoch)
    total = tcfg.epochs * steps_per_epoch
    xyz_all = demos.object_xyz()
    per_rank = max(1, tcfg.batch_size // dist.world)
    model.train()
    for epoch in range(start, tcfg.epochs):
        t0 = time.perf_counter()
        epoch_seed = cfg.seed * 1_000_003 + epoch
        torch.manual_seed(epoch_seed * dist.world + dist.rank)
        g = torch.Generator().manual_seed(epoch_seed * dist.world + dist.rank)
        rng = np.random.default_rng([epoch_seed, dist.rank])
        order = np.random.default_rng(epoch_seed).permutation(len(train_s))
        sums = {"loss": 0.0, "l1": 0.0, "kl": 0.0}
        for step in range(steps_per_epoch):
            lr = lr_at(tcfg, epoch * steps_per_epoch + step, total)
            for group in optim.param_groups:
                group["lr"] = lr
            rows = order[step * tcfg.batch_size:(step + 1) * tcfg.batch_size]
            rows = rows[dist.rank * per_rank:(dist.rank + 1) * per_rank] if dist.enabled else rows
            lag = None
            if tcfg.augment and tcfg.mel_jitter_steps > 0 and cfg.model.use_vibro:
                lag = rng.integers(0, tcfg.mel_jitter_steps + 1, len(rows))
            raw = train_s.gather(rows, mel_lag=lag)
            ctx = np.stack([provider.training(demos.labels(s), rng) for s in raw[SEGMENT]])
            batch = augment_batch(make_batch(raw, ctx, xyz_all[raw[SEGMENT]], norm, torch.device("cpu")), tcfg, g)
            batch = {k: v.to(dist.device) for k, v in batch.items()}
            with torch.autocast(dist.device.type, dtype=torch.bfloat16, enabled=tcfg.bf16):
                loss, parts = net(batch)
            optim.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), tcfg.grad_clip)
            optim.step()
            loss_value = float(loss.detach())
            sums["loss"] += loss_value
            sums["l1"] += parts["l1"]
            sums["kl"] += parts["kl"]
            if on_progress is not None and dist.main:
                # the epoch's running mean: at the epoch's end it is the loss metrics.json records
                on_progress(epoch * steps_per_epoch + step + 1, total,
                            f"epoch {epoch + 1}/{tcfg.epochs} loss {sums['loss'] / (step + 1):.4f}")
        elapsed = time.perf_counter() - t0
        val = _validate(model, val_s, provider, demos, norm, cfg, dist.device) if dist.main else None
        row = {"epoch": epoch + 1, **{k: dist.mean(v / steps_per_epoch) for k, v in sums.items()},
               **(val if val is not None else {"val_l1": None}), "lr": lr_at(tcfg, (epoch + 1) * steps_per_epoch - 1, total),
               "time_s": round(elapsed, 3),
               "samples_per_s": round(steps_per_epoch * tcfg.batch_size / max(elapsed, 1e-9), 2)}
        history.append(row)
        if dist.main:
            save_checkpoint(out, model, optim, epoch=epoch, metrics=history)
        dist.barrier()
    doc = {"kind": "train-policy", "context": cfg.context.value, "preset": cfg.preset, "seed": cfg.seed,
           "n_parameters": sum(p.numel() for p in model.parameters()), "world_size": dist.world,
           "n_train_steps": len(train_s), "n_val_steps": len(val_s), "epochs": history}
    if dist.main:
        write_json(out / "metrics.json", doc)
        save_weights(out / "model.safetensors", model)
    dist.barrier()
    dist.stop()
    return doc


def _main(argv: list[str] | None = None) -> None:
    """Entry point for ``torchrun -m tactilecli.policy.train DATASET --out RUN --context ...``."""
    p = argparse.ArgumentParser(prog="python -m tactilecli.policy.train")
    p.add_argument("dataset")
    p.add_argument("--out", required=True)
    p.add_argument("--context", required=True)
    p.add_argument("--rep", default=None)
    p.add_argument("--preset", default="cpu", help="a preset; 'state' is the --obs state model")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--epochs", type=int, default=None)
    p.add_argument("--batch-size", type=int, default=None)
    p.add_argument("--overrides", default=None, help="JSON {\"model.dim\": 64, \"train.lr\": 1e-3} (or {\"model\": {...}, \"train\": {...}})")
    p.add_argument("--resume", action="store_true")
    p.add_argument("--obs", default=None, choices=("vision", "state"))
    a = p.parse_args(argv)
    overrides: dict[str, Any] = flatten_overrides(json.loads(a.overrides)) if a.overrides else {}
    if a.epochs is not None:
        overrides["train.epochs"] = a.epochs
    if a.batch_size is not None:
        overrides["train.batch_size"] = a.batch_size
    train_policy(a.dataset, a.out, context=a.context, rep=a.rep, preset=a.preset, seed=a.seed,
                 overrides=overrides or None, resume=a.resume, obs=a.obs)


if __name__ == "__main__":
    _main()
