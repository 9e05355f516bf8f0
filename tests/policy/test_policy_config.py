from __future__ import annotations

import pytest

from tactilecli.errors import ConfigError
from tactilecli.policy.act.configuration import (
    PRESETS,
    ACTConfig,
    ContextKind,
    PolicyConfig,
    PolicyTrainConfig,
    preset_config,
)


@pytest.mark.parametrize("kind", list(ContextKind))
@pytest.mark.parametrize("preset", list(PRESETS))
def test_preset_round_trips_through_json(kind: ContextKind, preset: str) -> None:
    import json

    cfg = preset_config(preset, context=kind, seed=3, data={"context_dim": 0 if kind is ContextKind.none else 12})
    again = PolicyConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg
    assert again.model.use_position is (kind is not ContextKind.no_position)


def test_paper_training_defaults() -> None:
    t = PolicyTrainConfig()
    assert (t.batch_size, t.lr, t.weight_decay, t.epochs, t.val_fraction) == (32, 4e-4, 1e-4, 50, 0.2)
    m = ACTConfig()
    assert (m.chunk_size, m.n_action_steps, m.n_wrist_tokens, m.vibro_dim, m.action_dim) == (64, 32, 8, 256, 8)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_action_steps": 65}, "n_action_steps=65 > chunk_size=64"),
        ({"dim": 100, "n_heads": 8}, "dim=100 is not a multiple of n_heads=8"),
        ({"backbone_widths": (8, 16), "backbone_blocks": (1,)}, "backbone_widths has 2 stages"),
        ({"image_size": (16, 16)}, r"image_size=\[16, 16\]"),
        ({"dropout": 1.5}, "dropout=1.5"),
        ({"chunk_size": 0}, "chunk_size=0"),
    ],
)
def test_model_config_errors_name_the_field(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ACTConfig(**kwargs)


def test_train_config_errors() -> None:
    with pytest.raises(ConfigError, match="val_fraction=1.0"):
        PolicyTrainConfig(val_fraction=1.0)
    with pytest.raises(ConfigError, match="weight_decay=-1"):
        PolicyTrainConfig(weight_decay=-1)


def test_unknown_preset_context_and_override() -> None:
    with pytest.raises(ConfigError, match="--preset 'gpu'"):
        preset_config("gpu", context="none")
    with pytest.raises(ConfigError, match="--context 'label'"):
        preset_config("cpu", context="label")
    with pytest.raises(ConfigError, match="override 'model.width': unknown model field"):
        preset_config("cpu", context="none", overrides={"model": {"width": 3}})
    with pytest.raises(ConfigError, match="unknown section 'optim'"):
        preset_config("cpu", context="none", overrides={"optim": {}})


def test_from_dict_rejects_bad_documents() -> None:
    with pytest.raises(ConfigError, match="context='x'"):
        PolicyConfig.from_dict({"context": "x"}, source="run/config.json")
    with pytest.raises(ConfigError, match="run/config.json"):
        PolicyConfig.from_dict({"context": "none", "model": {"nonsense": 1}}, source="run/config.json")
