"""The context-aware ACT policy: configuration, model, training, rollouts, the experiment suite."""

from __future__ import annotations

import importlib
from typing import Any

# Lazy re-exports: importing the package (the CLI does, for --help) must not import torch.
_EXPORTS: dict[str, str] = {
    "ACTConfig": "tactilecli.policy.act.configuration",
    "ContextACT": "tactilecli.policy.act.modeling",
    "ContextKind": "tactilecli.policy.act.configuration",
    "PolicyConfig": "tactilecli.policy.act.configuration",
    "PolicyRunner": "tactilecli.policy.runtime",
    "TrainConfig": "tactilecli.policy.act.configuration",
    "VARIANTS": "tactilecli.policy.experiment",
    "evaluate_policy": "tactilecli.policy.rollout",
    "load_policy": "tactilecli.policy.checkpoint",
    "open_demos": "tactilecli.policy.data",
    "preset_config": "tactilecli.policy.act.configuration",
    "run_policy_experiment": "tactilecli.policy.experiment",
    "train_policy": "tactilecli.policy.train",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
