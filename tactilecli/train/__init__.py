"""Training of the representation model: data, configuration, loop, checkpoints, prediction."""

from __future__ import annotations

from tactilecli._lazy import lazy_exports

# Lazy re-exports (tactilecli._lazy): importing the package, or one light submodule of it, does not
# import torch until a name that needs it is used.
_EXPORTS: dict[str, str] = {
    "LoadedRun": "tactilecli.train.checkpoint",
    "PRESETS": "tactilecli.train.config",
    "ProgressFn": "tactilecli.progress",
    "RepConfig": "tactilecli.train.config",
    "TrainConfig": "tactilecli.train.config",
    "class_anchor_texts": "tactilecli.train.loop",
    "load_run": "tactilecli.train.checkpoint",
    "resolve_config": "tactilecli.train.config",
    "train_rep": "tactilecli.train.loop",
}

__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
