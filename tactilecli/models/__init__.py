"""The token-learner representation model: encoders, selection, heads, losses."""

from tactilecli.models.config import HEADS, MODALITIES, NORMS, SELECTIONS, ModelConfig
from tactilecli.models.losses import ce_loss, triplet_loss
from tactilecli.models.model import Output, TactileRepModel, text_projection

__all__ = [
    "HEADS",
    "MODALITIES",
    "NORMS",
    "SELECTIONS",
    "ModelConfig",
    "Output",
    "TactileRepModel",
    "ce_loss",
    "text_projection",
    "triplet_loss",
]
