"""ACT in three files: configuration, modelling, processing (plus the from-scratch backbones)."""

from __future__ import annotations

import importlib
from typing import Any

# Lazy re-exports: importing the package (the CLI does, for --help) must not import torch.
_EXPORTS: dict[str, str] = {
    "ACTConfig": "tactilecli.policy.act.configuration",
    "ContextACT": "tactilecli.policy.act.modeling",
    "ContextKind": "tactilecli.policy.act.configuration",
    "Normalizer": "tactilecli.policy.act.processing",
    "PolicyConfig": "tactilecli.policy.act.configuration",
    "TrainConfig": "tactilecli.policy.act.configuration",
    "preset_config": "tactilecli.policy.act.configuration",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
