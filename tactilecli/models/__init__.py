"""The token-learner representation model: encoders, selection, heads, losses."""

from __future__ import annotations

from tactilecli._lazy import lazy_exports

# Lazy re-exports (tactilecli._lazy): importing the package, or one light submodule of it, does not
# import torch until a name that needs it is used.
_EXPORTS: dict[str, str] = {
    "HEADS": "tactilecli.models.config",
    "MODALITIES": "tactilecli.models.config",
    "ModelConfig": "tactilecli.models.config",
    "NORMS": "tactilecli.models.config",
    "Output": "tactilecli.models.model",
    "SELECTIONS": "tactilecli.models.config",
    "TactileRepModel": "tactilecli.models.model",
    "ce_loss": "tactilecli.models.losses",
    "text_projection": "tactilecli.models.model",
    "triplet_loss": "tactilecli.models.losses",
}

__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
