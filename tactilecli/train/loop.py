"""``train_rep``: the representation training loop (Appendix A protocol).

Read top to bottom: resolve the configuration, open the dataset and split the ``train`` trials
80/20 stratified by configuration, embed the training prompts, then per epoch: shuffle, train on
batches of trials with the summed per-axis triplet loss (or CE), step the cosine schedule,
validate, write metrics and a resume checkpoint. Distributed when launched by ``torchrun``
(``WORLD_SIZE`` > 1): each global batch is split over the processes, gradients are averaged by
DDP (gloo on CPU, NCCL on GPU), rank 0 writes the files.
"""

from __future__ import annotations

import os
import time
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tactilecli.config import to_dict
from tactilecli.dataset import Dataset, open_dataset
from tactilecli.errors import ConfigError, DatasetError, ModelError
from tactilecli.features.normalizer import Normalizer
from tactilecli.jsonio import read_json, write_json
from tactilecli.labels import AXES, AXIS_CLASSES
from tactilecli.models import TactileRepModel, ce_loss, triplet_loss
from tactilecli.progress import ProgressFn
from tactilecli.text import TRAINING_PROMPTS, embed_texts, model_id
from tactilecli.train.checkpoint import RUN_FORMAT, load_state, save_state, write_tensors
from tactilecli.train.config import resolve_config
from tactilecli.train.data import build_index, collate, stratified_split
from tactilecli.train.distributed import Dist
from tactilecli.train.predict import accuracy, classify, predict

__all__ = ["ProgressFn", "class_anchor_texts", "train_rep"]


def class_anchor_texts() -> dict[str, torch.Tensor]:
    """Training anchors in the 384-d text space, (C_axis, 384) per axis: the mean of the unit
    embeddings of a class's prompts, re-normalised (so "granular" and "particle" give one anchor)."""
    out = {}
    for axis in AXES:
        rows = []
        for cls in AXIS_CLASSES[axis]:
            e = embed_texts(TRAINING_PROMPTS[axis][cls]).mean(0)
            rows.append(e / np.linalg.norm(e))
        out[axis] = torch.from_numpy(np.stack(rows).astype(np.float32))
    return out


def _as_dataset(dataset: Dataset | str | os.PathLike[str]) -> Dataset:
    return dataset if isinstance(dataset, Dataset) else open_dataset(dataset)


def _noise_scale(anneal: float, epoch: int, epochs: int) -> float:
    """Multiplier of the selection noise in ``epoch`` (0-based): linear from 1 to 0 over the first
    ``anneal * epochs`` epochs, then 0; always 1 when ``anneal`` is 0."""
    if anneal <= 0:
        return 1.0
    return max(0.0, 1.0 - epoch / (anneal * epochs))


def train_rep(
    dataset: Dataset | str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    preset: str = "cpu",
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
    resume: bool = False,
    on_progress: ProgressFn | None = None,
) -> dict[str, Any]:
    """Train the token-learner model on the ``train`` split of ``dataset``; write RUN/ at ``out``.

    Returns the metrics document (``RUN/metrics.json``) plus ``run`` (the folder).
    """
    cfg = resolve_config(preset, overrides)
    mcfg, tcfg = cfg.model, cfg.training
    dist = Dist()
    rank, world = dist.rank, dist.world
    run = Path(out)
    ds = _as_dataset(dataset)
    if "train" not in ds.splits:
        raise DatasetError(f"{ds.path}: no 'train' split (splits: {', '.join(ds.splits) or 'none'})")
    if ds.n_mics != mcfg.n_mics:
        mcfg.n_mics = ds.n_mics
    if tuple(ds.mel.shape[2:]) != (mcfg.n_mels, mcfg.n_frames):
        mcfg.n_mels, mcfg.n_frames = int(ds.mel.shape[2]), int(ds.mel.shape[3])
        mcfg.__post_init__()
    if world > 1 and tcfg.batch_size < world:
        raise ConfigError(f"training.batch_size {tcfg.batch_size}: expected >= the {world} processes")

    # ---- data -----------------------------------------------------------------------------
    train_ids = ds.split("train")
    full = build_index(ds, train_ids, include_transit=tcfg.include_transit)
    tr_pos, va_pos = stratified_split(full.config_keys(), tcfg.val_fraction, seed)
    if len(tr_pos) < 2:
        raise DatasetError(f"{ds.path}: {len(tr_pos)} training trial(s) after the split (expected at least 2)")
    norm = Normalizer.from_stats(ds.stats, where=str(ds.path / "stats.json"))
    anchors_text = class_anchor_texts()

    config = {
        "format": RUN_FORMAT,
        "version": 1,
        "preset": preset,
        "seed": seed,
        "model": mcfg.to_dict(),
        "training": to_dict(tcfg),
        "data": {
            "dataset": str(ds.path),
            "train_trials": [full.trial_ids[i] for i in tr_pos],
            "val_trials": [full.trial_ids[i] for i in va_pos],
            "n_mics": ds.n_mics,
            "stats": norm.to_dict(),
        },
        "anchors": {"text_model": model_id(), "prompts": TRAINING_PROMPTS, "combine": "mean of unit prompt embeddings",
                    "projection": f"fixed semi-orthogonal 384->{mcfg.d_obj}, seed {mcfg.text_proj_seed}"},
        "world_size": world,
    }

    # ---- run folder -----------------------------------------------------------------------
    start_epoch = 0
    history: list[dict[str, Any]] = []
    if rank == 0:
        _prepare_run(run, config, resume)
    dist.start()
    torch.manual_seed(seed)
    threads = tcfg.threads or max(1, (os.cpu_count() or 1) // world)
    torch.set_num_threads(threads)

    model = TactileRepModel(mcfg)
    model.channels_last = tcfg.channels_last
    if tcfg.compile:
        for name in list(model.encoders):
            model.encoders[name] = torch.compile(model.encoders[name])
    optim = torch.optim.Adam(model.parameters(), lr=tcfg.lr, weight_decay=tcfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(optim, T_max=tcfg.epochs)
    dist.barrier()
    if resume and (run / "checkpoints" / "last.json").is_file():
        start_epoch, history = load_state(run, model, optim, sched)
    ddp = torch.nn.parallel.DistributedDataParallel(model, find_unused_parameters=True) if world > 1 else model
    anchors = {a: model.anchor_space(t) for a, t in anchors_text.items()}
    if rank == 0:
        # text.<axis>: the 384-d anchors (load_run maps them with the model); object.<axis>: the same in
        # the object space, as trained against, which the report draws (it never rebuilds the model).
        write_tensors(run / "anchors.safetensors",
                      {**{f"text.{a}": t for a, t in anchors_text.items()}, **{f"object.{a}": t for a, t in anchors.items()}},
                      metadata={"text_model": model_id()})

    amp = torch.autocast("cpu", dtype=torch.bfloat16) if tcfg.amp == "bf16" else nullcontext()
    n_tr = len(tr_pos)
    for epoch in range(start_epoch, tcfg.epochs):
        t0 = time.perf_counter()
        model.train()
        model.noise_scale = _noise_scale(tcfg.select_noise_anneal, epoch, tcfg.epochs)
        order = np.random.default_rng([seed, epoch]).permutation(n_tr)
        g = torch.Generator().manual_seed(seed * 1_000_003 + epoch)
        losses = []
        for s in range(0, n_tr, tcfg.batch_size):
            chunk_pos = [tr_pos[i] for i in order[s : s + tcfg.batch_size]]
            if len(chunk_pos) < 2:
                continue  # one trial has no in-batch negatives
            mine = chunk_pos[rank::world]
            batch = collate(full, mine, norm, augment=tcfg.augment, noise_sigma=tcfg.noise_sigma, generator=g,
                            windows_per_ep=tcfg.windows_per_ep)
            with amp:
                outp = ddp(batch, generator=g, chunk=tcfg.chunk)
            emb = outp.embedding.float()
            if mcfg.head == "ce":
                assert outp.logits is not None
                loss, _ = ce_loss({a: v.float() for a, v in outp.logits.items()}, batch["labels"])
            else:
                loss, _ = triplet_loss(emb, anchors, batch["labels"], margin=tcfg.margin,
                                       object_anchored=tcfg.object_anchored)
            optim.zero_grad(set_to_none=True)
            loss.backward()
            optim.step()
            losses.append(float(loss.detach()))
        lr = optim.param_groups[0]["lr"]
        sched.step()
        entry: dict[str, Any] = {"epoch": epoch + 1, "loss": float(np.mean(losses)) if losses else float("nan"),
                                 "lr": lr}
        if rank == 0:
            if va_pos and ((epoch + 1) % tcfg.val_every == 0 or epoch + 1 == tcfg.epochs):
                pred = predict(model, full, norm, va_pos, eval_batch=tcfg.eval_batch, chunk=tcfg.chunk, seed=seed)
                entry["val_accuracy"] = accuracy(full.labels[va_pos], classify(model, pred, anchors))
            else:
                entry["val_accuracy"] = {**{a: None for a in AXES}, "mean": None}
            entry["time_s"] = round(time.perf_counter() - t0, 3)
            history.append(entry)
            write_json(run / "metrics.json", {"kind": "train-rep", "epochs": history})
            save_state(run, model, optim, sched, epoch + 1, history)
        dist.barrier()
        if on_progress is not None and rank == 0:
            va = entry["val_accuracy"]["mean"]
            on_progress(epoch + 1, tcfg.epochs, f"loss {entry['loss']:.4f}" + (f" val {va:.2f}" if va is not None else ""))
    if rank == 0:
        write_tensors(run / "model.safetensors", model.state_dict(), metadata={"format": RUN_FORMAT})
        if not history:
            history = read_json(run / "metrics.json", error=ModelError)["epochs"]
    dist.barrier()
    dist.stop()
    return {"kind": "train-rep", "run": str(run), "epochs": history}


def _prepare_run(run: Path, config: dict[str, Any], resume: bool) -> None:
    """Create RUN/ (or check it when resuming) and write config.json."""
    cfg_file = run / "config.json"
    if run.exists() and not run.is_dir():
        raise ConfigError(f"--out {run}: exists and is not a folder")
    if cfg_file.is_file():
        if not resume:
            raise ConfigError(f"--out {run}: already holds a run (config.json); pass --resume to continue it or choose another --out")
        old = read_json(cfg_file, error=ModelError)
        diffs = [k for k in ("preset", "seed", "model", "training", "data") if old.get(k) != _plain(config.get(k))]
        if diffs:
            raise ConfigError(
                f"--resume {run}: the stored config.json differs in {', '.join(diffs)} (expected the same dataset, "
                "preset, seed and options as the interrupted run)"
            )
        if (run / "model.safetensors").is_file() and not (run / "checkpoints" / "last.json").is_file():
            raise ModelError(f"{run}: model.safetensors exists but no checkpoints/last.json to resume from")
    elif run.is_dir() and any(run.iterdir()):
        raise ConfigError(f"--out {run}: folder exists, is not empty and holds no run (config.json)")
    run.mkdir(parents=True, exist_ok=True)
    write_json(cfg_file, config)


def _plain(x: Any) -> Any:
    import json

    return json.loads(json.dumps(x))
