"""Training configuration and presets (``cpu`` for this 2-core box, ``paper`` for a GPU)."""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, fields
from typing import Any

from tactilecli.errors import ConfigError
from tactilecli.models.config import ModelConfig

__all__ = ["PRESETS", "TrainConfig", "resolve_config"]


@dataclass
class TrainConfig:
    """Optimisation and data options of ``train-rep`` (Appendix A, "Training protocol")."""

    # schedule (paper: 200 epochs, batch 32 trials, Adam 1e-4, no weight decay, cosine annealing)
    epochs: int = 200
    batch_size: int = 32
    lr: float = 1e-4
    weight_decay: float = 0.0
    # loss
    margin: float = 0.2
    object_anchored: bool = False
    #: fraction of the epochs over which ``model.select_noise`` decays linearly to 0 (0: constant),
    #: so the last epochs train on the same deterministic top-K that evaluation uses
    select_noise_anneal: float = 0.0
    # data
    val_fraction: float = 0.2
    #: validate every this many epochs and after the last (the validation pass reads every window
    #: of every validation trial: with ``windows_per_ep`` it can cost more than the epoch itself)
    val_every: int = 1
    include_transit: bool = False
    augment: bool = True
    #: windows drawn per EP and trial for each training step (0: every window); evaluation and
    #: validation always use every window
    windows_per_ep: int = 0
    noise_sigma: float = 0.02
    # speed
    threads: int = 0  # 0: the machine's cores divided by the processes
    amp: str = "none"  # none | bf16 (autocast)
    channels_last: bool = False
    compile: bool = False
    chunk: int = 512  # windows per no-grad encoder call
    eval_batch: int = 8  # trials per evaluation batch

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

_MODEL_KEYS = {f.name for f in fields(ModelConfig)}
_TRAIN_KEYS = {f.name for f in fields(TrainConfig)}


def resolve_config(preset: str, overrides: dict[str, Any] | None) -> tuple[ModelConfig, TrainConfig]:
    """Preset defaults, then ``overrides``: ``{"epochs": 5, "model.k": 9, "model": {...}}``.

    A flat key names a training field, ``model.<field>`` (or a ``model`` mapping) a model field.
    An override that implies another setting sets it unless that one is given too:
    ``model.selection`` other than ``topk`` turns ``model.nograd_unselected`` off.
    """
    if preset not in PRESETS:
        raise ConfigError(f"--preset {preset!r}: expected one of {', '.join(PRESETS)}")
    spec = copy.deepcopy(PRESETS[preset])
    explicit: set[str] = set()  # model fields the caller set
    for key, value in (overrides or {}).items():
        if key == "model" and isinstance(value, dict):
            items = [(f"model.{k}", v) for k, v in value.items()]
        elif key == "training" and isinstance(value, dict):
            items = list(value.items())
        else:
            items = [(key, value)]
        for k, v in items:
            if k.startswith("model."):
                name = k.split(".", 1)[1]
                if name not in _MODEL_KEYS:
                    raise ConfigError(f"override {k!r}: unknown model field (expected one of {sorted(_MODEL_KEYS)})")
                spec["model"][name] = v
                explicit.add(name)
            else:
                name = k.split(".", 1)[1] if k.startswith("training.") else k
                if name not in _TRAIN_KEYS:
                    raise ConfigError(f"override {k!r}: unknown training field (expected one of {sorted(_TRAIN_KEYS)})")
                spec["training"][name] = v
    # Settings an option implies: only top-K selection leaves windows unselected, so another
    # selection turns a preset's no-grad pass for unselected windows off (set both to be told).
    if spec["model"].get("selection", "topk") != "topk" and "nograd_unselected" not in explicit:
        spec["model"]["nograd_unselected"] = False
    try:
        model = ModelConfig(**spec["model"])
        training = TrainConfig(**spec["training"])
    except TypeError as exc:
        raise ConfigError(f"preset {preset!r}: {exc}") from exc
    return model, training


def train_config_json(cfg: TrainConfig) -> dict[str, Any]:
    return asdict(cfg)
