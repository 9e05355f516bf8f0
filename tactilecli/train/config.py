"""Configuration of ``train-rep``: the model and the training, their presets, one resolver.

``resolve_config(preset, overrides) -> RepConfig``: the preset's values, then the overrides,
``section.field=value`` with the sections ``model`` (:class:`~tactilecli.models.config.ModelConfig`)
and ``training`` (:class:`TrainConfig`); a bare field name is a training field (``epochs=5`` is
``training.epochs=5``). Parsing, type coercion and the error lines are the shared
:mod:`tactilecli.config`. Presets: ``cpu`` for this 2-core box, ``paper`` for a GPU, ``tiny``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

from tactilecli.config import apply_overrides, from_dict, to_dict
from tactilecli.errors import ConfigError
from tactilecli.models.config import ModelConfig

__all__ = ["PRESETS", "RepConfig", "TrainConfig", "resolve_config"]


@dataclass
class TrainConfig:
    """Optimisation and data options of ``train-rep`` (Appendix A, "Training protocol").

    Args:
        epochs: passes over the training trials (paper: 200).
        batch_size: trials per batch (paper: 32); >= 2, the triplets need in-batch negatives.
        lr: Adam learning rate (paper: 1e-4), annealed by a cosine over ``epochs``.
        weight_decay: Adam weight decay (paper: 0).
        margin: triplet-loss margin.
        object_anchored: anchor the triplets on the object embedding instead of the text anchors.
        select_noise_anneal: fraction of the epochs over which ``model.select_noise`` decays
            linearly to 0 (0: constant), so the last epochs train on the same deterministic
            top-K that evaluation uses; 0 to 1.
        val_fraction: share of the ``train`` trials held out for validation, stratified by
            configuration; 0 <= f < 1.
        val_every: validate every this many epochs and after the last (the validation pass reads
            every window of every validation trial: with ``windows_per_ep`` it can cost more than
            the epoch itself).
        include_transit: also feed the windows between EPs (``transit``) to the model.
        augment: time/frequency stripe dropping on the log-mel and Gaussian noise on the series.
        windows_per_ep: windows drawn per EP and trial for each training step (0: every window);
            evaluation and validation always use every window.
        noise_sigma: standard deviation of the Gaussian noise on the normalised force and
            velocity windows when ``augment``.
        threads: torch threads (0: the machine's cores divided by the processes).
        amp: ``none`` or ``bf16`` (autocast the forward pass).
        channels_last: feed the vibrotactile CNN channels-last tensors.
        compile: ``torch.compile`` each encoder.
        chunk: windows per no-grad encoder call.
        eval_batch: trials per evaluation batch.
    """

    # schedule (paper: 200 epochs, batch 32 trials, Adam 1e-4, no weight decay, cosine annealing)
    epochs: int = 200
    batch_size: int = 32
    lr: float = 1e-4
    weight_decay: float = 0.0
    # loss
    margin: float = 0.2
    object_anchored: bool = False
    select_noise_anneal: float = 0.0
    # data
    val_fraction: float = 0.2
    val_every: int = 1
    include_transit: bool = False
    augment: bool = True
    windows_per_ep: int = 0
    noise_sigma: float = 0.02
    # speed
    threads: int = 0
    amp: str = "none"
    channels_last: bool = False
    compile: bool = False
    chunk: int = 512
    eval_batch: int = 8

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "chunk", "eval_batch", "val_every"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"training.{name} {getattr(self, name)}: expected >= 1")
        if self.batch_size < 2:
            raise ConfigError(f"training.batch_size {self.batch_size}: expected >= 2 (triplets need in-batch negatives)")
        if not self.lr > 0:
            raise ConfigError(f"training.lr {self.lr}: expected > 0")
        if self.weight_decay < 0:
            raise ConfigError(f"training.weight_decay {self.weight_decay}: expected >= 0")
        if not 0.0 <= self.val_fraction < 1.0:
            raise ConfigError(f"training.val_fraction {self.val_fraction}: expected 0 <= f < 1")
        if self.margin < 0:
            raise ConfigError(f"training.margin {self.margin}: expected >= 0")
        if self.amp not in ("none", "bf16"):
            raise ConfigError(f"training.amp {self.amp!r}: expected 'none' or 'bf16'")
        if self.threads < 0:
            raise ConfigError(f"training.threads {self.threads}: expected >= 0")
        if not 0.0 <= self.select_noise_anneal <= 1.0:
            raise ConfigError(f"training.select_noise_anneal {self.select_noise_anneal}: expected 0 <= f <= 1")
        if self.windows_per_ep < 0:
            raise ConfigError(f"training.windows_per_ep {self.windows_per_ep}: expected >= 0 (0: every window)")
        if self.noise_sigma < 0:
            raise ConfigError(f"training.noise_sigma {self.noise_sigma}: expected >= 0")


#: Presets: ``paper`` is the paper's configuration (for a GPU); ``cpu`` trains on the small
#: benchmark within the demo's budget on a 2-core CPU (measured in docs/results.md).
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "paper": {
        "model": {"cnn_widths": [64, 128, 256, 512], "norm": "batch", "nograd_unselected": False},
        "training": {"epochs": 200, "batch_size": 32, "lr": 1e-4},
    },
    # measured (docs/results.md): the information is in the vibrotactile band statistics (the
    # probes reach 0.94-0.98), the PANN CNN cannot be trained on them in a 2-core budget, force
    # tokens let the model memorise the training trials, and on this world's EPs, whose windows
    # repeat one commanded cycle, averaging each EP's tokens beats choosing 18 of them (rank-ordered
    # flatten 0.60 / 0.69, per-EP quota 0.73-0.75 / 0.72-0.78, mean per EP 0.80-0.85 / 0.82-0.86 on the
    # small benchmark, seeds 0-1). So: band-statistics tokens, mean per EP, 150 epochs. The
    # token learner is ``--selection topk`` (``model.ep_quota`` for its per-EP variant).
    "cpu": {
        "model": {"cnn_widths": [16, 32, 64, 128], "norm": "group", "nograd_unselected": False, "select_noise": 0.0,
                  "modalities": ["vibro"], "vibro_encoder": "bands", "selection": "mean_per_ep"},
        "training": {"epochs": 150, "batch_size": 8, "lr": 1e-3, "object_anchored": True},
    },
    # a few seconds on any machine: CLI tests and smoke runs
    "tiny": {
        "model": {"cnn_widths": [4, 8], "norm": "group", "nograd_unselected": True, "d_token": 32,
                  "d_hidden": 32, "d_obj": 32, "mlp_hidden": 32, "k": 4},
        "training": {"epochs": 2, "batch_size": 4, "lr": 1e-3},
    },
}

@dataclass
class RepConfig:
    """The resolved configuration of a representation run (``RUN/config.json`` holds its two
    sections beside the run's data facts).

    Args:
        model: the token-learner model (:class:`~tactilecli.models.config.ModelConfig`).
        training: optimisation and data options (:class:`TrainConfig`).
    """

    model: ModelConfig = field(default_factory=ModelConfig)
    training: TrainConfig = field(default_factory=TrainConfig)

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)

    @classmethod
    def from_dict(cls, doc: dict[str, Any], *, source: str | None = None) -> RepConfig:
        return from_dict(cls, doc, source=source)


def resolve_config(preset: str, overrides: dict[str, Any] | None) -> RepConfig:
    """Preset defaults, then ``overrides``: ``{"model.k": 9, "training.epochs": 5}`` (a bare name,
    ``"epochs"``, is a training field; section mappings ``{"model": {...}}`` work too).

    An override that implies another setting sets it unless that one is given too:
    ``model.selection`` other than ``topk`` turns ``model.nograd_unselected`` off.
    """
    if preset not in PRESETS:
        raise ConfigError(f"--preset {preset!r}: expected one of {', '.join(PRESETS)}")
    spec = copy.deepcopy(PRESETS[preset])
    explicit = apply_overrides(RepConfig, spec, overrides, default_section="training")
    # Settings an option implies: only top-K selection leaves windows unselected, so another
    # selection turns a preset's no-grad pass for unselected windows off (set both to be told).
    if spec["model"].get("selection", "topk") != "topk" and "model.nograd_unselected" not in explicit:
        spec["model"]["nograd_unselected"] = False
    return from_dict(RepConfig, spec)
