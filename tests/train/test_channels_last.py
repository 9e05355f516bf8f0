"""training.channels_last reaches the vibrotactile encoder: its first convolution sees channels_last input."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tactilecli.models import ModelConfig, TactileRepModel
from tactilecli.train import loop, resolve_config, train_rep
from tests.train.synth import make_dataset


def _first_conv_layouts(model: TactileRepModel, seen: list[bool]) -> None:
    conv = next(m for m in model.encoders["vibro"].modules() if isinstance(m, torch.nn.Conv2d))
    conv.register_forward_pre_hook(
        lambda _mod, args: seen.append(args[0].is_contiguous(memory_format=torch.channels_last)))


def test_the_model_attribute_sets_the_conv_input_layout() -> None:
    cfg = ModelConfig(modalities=("vibro",), cnn_widths=(4, 8), norm="group", d_token=16, d_hidden=16, d_obj=16,
                      mlp_hidden=16, k=2)
    model = TactileRepModel(cfg)
    seen: list[bool] = []
    _first_conv_layouts(model, seen)
    mel = torch.randn(3, 2, 64, 69)  # two microphones: a plain contiguous tensor is not channels_last
    assert not mel.is_contiguous(memory_format=torch.channels_last)
    model.encode_windows({"mel": mel}, "vibro")
    model.channels_last = True
    model.encode_windows({"mel": mel}, "vibro")
    assert seen == [False, True]


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("cl") / "ds")


@pytest.mark.parametrize("flag", [False, True])
def test_train_rep_wires_training_channels_last(store: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                flag: bool) -> None:
    cfg = resolve_config("tiny", {"training.channels_last": flag})
    mcfg, tcfg = cfg.model, cfg.training
    assert mcfg.vibro_encoder == "cnn" and tcfg.channels_last is flag
    seen: list[bool] = []

    class Recording(TactileRepModel):
        def __init__(self, config: ModelConfig) -> None:
            super().__init__(config)
            _first_conv_layouts(self, seen)

    monkeypatch.setattr(loop, "TactileRepModel", Recording)
    train_rep(store, tmp_path / "run", preset="tiny", overrides={"epochs": 1, "channels_last": flag})
    assert seen and set(seen) == {flag}
