"""The context-aware ACT policy: configuration, model, training, rollouts, the experiment suite."""

from __future__ import annotations

from tactilecli._lazy import lazy_exports

# Lazy re-exports: importing the package (the CLI does, for --help) must not import torch.
_EXPORTS: dict[str, str] = {
    "ACTConfig": "tactilecli.policy.act.configuration",
    "ContextACT": "tactilecli.policy.act.modeling",
    "ContextKind": "tactilecli.policy.act.configuration",
    "PolicyConfig": "tactilecli.policy.act.configuration",
    "PolicyTrainConfig": "tactilecli.policy.act.configuration",
    "PolicyRunner": "tactilecli.policy.runtime",
    "VARIANTS": "tactilecli.policy.experiment",
    "evaluate_policy": "tactilecli.policy.rollout",
    "load_policy": "tactilecli.policy.checkpoint",
    "open_demos": "tactilecli.policy.data",
    "position_follow": "tactilecli.policy.diagnostics",
    "preset_config": "tactilecli.policy.act.configuration",
    "run_policy_experiment": "tactilecli.policy.experiment",
    "train_policy": "tactilecli.policy.train",
}

__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
