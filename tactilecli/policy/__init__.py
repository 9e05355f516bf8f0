"""The context-aware ACT policy: configuration, model, training, rollouts, the experiment suite."""

from tactilecli.policy.act.configuration import ACTConfig, ContextKind, PolicyConfig, TrainConfig, preset_config
from tactilecli.policy.act.modeling import ContextACT
from tactilecli.policy.checkpoint import load_policy
from tactilecli.policy.data import open_demos
from tactilecli.policy.experiment import VARIANTS, run_policy_experiment
from tactilecli.policy.rollout import evaluate_policy
from tactilecli.policy.runtime import PolicyRunner
from tactilecli.policy.train import train_policy

__all__ = [
    "ACTConfig",
    "ContextACT",
    "ContextKind",
    "PolicyConfig",
    "PolicyRunner",
    "TrainConfig",
    "VARIANTS",
    "evaluate_policy",
    "load_policy",
    "open_demos",
    "preset_config",
    "run_policy_experiment",
    "train_policy",
]
