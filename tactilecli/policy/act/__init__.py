"""ACT in three files: configuration, modelling, processing (plus the from-scratch backbones)."""

from tactilecli.policy.act.configuration import ACTConfig, ContextKind, PolicyConfig, TrainConfig, preset_config
from tactilecli.policy.act.modeling import ContextACT
from tactilecli.policy.act.processing import Normalizer

__all__ = ["ACTConfig", "ContextACT", "ContextKind", "Normalizer", "PolicyConfig", "TrainConfig", "preset_config"]
