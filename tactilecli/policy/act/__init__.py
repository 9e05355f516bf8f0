"""ACT in three files: configuration, modelling, processing (plus the from-scratch backbones)."""

from __future__ import annotations

from tactilecli._lazy import lazy_exports

# Lazy re-exports: importing the package (the CLI does, for --help) must not import torch.
_EXPORTS: dict[str, str] = {
    "ACTConfig": "tactilecli.policy.act.configuration",
    "ContextACT": "tactilecli.policy.act.modeling",
    "ContextKind": "tactilecli.policy.act.configuration",
    "Normalizer": "tactilecli.features.normalizer",
    "PolicyConfig": "tactilecli.policy.act.configuration",
    "PolicyTrainConfig": "tactilecli.policy.act.configuration",
    "preset_config": "tactilecli.policy.act.configuration",
}

__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
