"""Training of the representation model: data, configuration, loop, checkpoints, prediction."""

from tactilecli.train.checkpoint import LoadedRun, load_run
from tactilecli.train.config import PRESETS, TrainConfig, resolve_config
from tactilecli.train.loop import ProgressFn, class_anchor_texts, train_rep

__all__ = [
    "PRESETS",
    "LoadedRun",
    "ProgressFn",
    "TrainConfig",
    "class_anchor_texts",
    "load_run",
    "resolve_config",
    "train_rep",
]
