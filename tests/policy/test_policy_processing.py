from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from tactilecli.errors import ConfigError, ModelError
from tactilecli.features.normalizer import Normalizer
from tactilecli.policy.act.configuration import PolicyTrainConfig
from tactilecli.policy.act.processing import augment_batch, images_to_tensor


@given(arrays(np.float32, (20, 8), elements=st.floats(-3, 3, width=32)))
def test_scaling_maps_training_range_to_unit_interval(x: np.ndarray) -> None:
    norm = Normalizer.fit({"qpos": x}, np.zeros((1, 2, 4, 4), np.float32))
    s = norm.scale("qpos", x)
    assert s.min() >= -1.0 - 1e-5 and s.max() <= 1.0 + 1e-5
    np.testing.assert_allclose(norm.unscale("qpos", s), x, atol=1e-5)


def test_constant_dimension_is_not_divided_by_zero() -> None:
    x = np.ones((5, 3), np.float32)
    norm = Normalizer.fit({"object_xyz": x}, np.zeros((1, 1, 2, 2)))
    assert np.all(np.isfinite(norm.scale("object_xyz", x)))


def test_normalizer_round_trip_and_bad_block() -> None:
    norm = Normalizer.fit({"qpos": np.arange(16, dtype=np.float32).reshape(2, 8)}, np.full((2, 1, 3, 3), -40.0))
    again = Normalizer.from_dict(norm.to_dict(), source="x")
    np.testing.assert_array_equal(again.low["qpos"], norm.low["qpos"])
    assert again.mean["mel"] == pytest.approx(-40.0)
    with pytest.raises(ModelError, match="run/config.json: normalisation block is incomplete"):
        Normalizer.from_dict({"low": {}}, source="run/config.json")


def test_normalizer_reads_policy_runs_written_before_the_one_normalizer() -> None:
    old = {"low": {"qpos": [0.0] * 8}, "high": {"qpos": [2.0] * 8}, "mel_mean": -40.0, "mel_std": 20.0}
    norm = Normalizer.from_dict(old, source="run/config.json")
    assert norm.mean["mel"] == -40.0 and norm.std["mel"] == 20.0
    np.testing.assert_allclose(norm.scale_mel(np.full((1, 1, 2, 2), -20.0)), 1.0)
    np.testing.assert_allclose(norm.scale("qpos", np.full((1, 8), 2.0)), 1.0)
    doc = norm.to_dict()
    assert doc["mel"] == {"mean": -40.0, "std": 20.0} and doc["low"] == old["low"] and "mel_mean" not in doc
    assert Normalizer.from_dict(doc, source="x").to_dict() == doc


def test_images_to_unit_range() -> None:
    img = np.zeros((2, 4, 5, 3), np.uint8)
    img[0, 0, 0] = (255, 128, 0)
    t = images_to_tensor(img)
    assert t.shape == (2, 3, 4, 5) and t.dtype == torch.float32
    assert t[0, 0, 0, 0] == 1.0 and t[0, 1, 0, 0] == pytest.approx(128 / 255)


def _batch() -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    return {"ext": torch.rand(4, 3, 32, 32, generator=g), "wrist": torch.rand(4, 3, 32, 32, generator=g),
            "qpos": torch.zeros(4, 8), "object_xyz": torch.zeros(4, 3), "mel": torch.ones(4, 2, 64, 139)}


def test_augmentation_is_reproducible_and_in_range() -> None:
    cfg = PolicyTrainConfig()
    a = augment_batch(_batch(), cfg, torch.Generator().manual_seed(5))
    b = augment_batch(_batch(), cfg, torch.Generator().manual_seed(5))
    c = augment_batch(_batch(), cfg, torch.Generator().manual_seed(6))
    for key in a:
        assert torch.equal(a[key], b[key])
    assert not torch.equal(a["ext"], c["ext"])
    assert a["ext"].min() >= 0 and a["ext"].max() <= 1
    assert a["qpos"].abs().sum() > 0 and a["object_xyz"].abs().sum() > 0  # noise added
    dropped = (a["mel"] == 0).float().mean()
    assert 0 < dropped < 0.5  # stripes set to the mean (0), most of the window kept


def test_mel_dropout_silences_whole_windows_only() -> None:
    cfg = PolicyTrainConfig(mel_stripes=0, mel_dropout=0.5)
    big = {**_batch(), "mel": torch.ones(400, 2, 64, 139), "qpos": torch.zeros(400, 8), "object_xyz": torch.zeros(400, 3)}
    a = augment_batch(big, cfg, torch.Generator().manual_seed(3))
    per_window = (a["mel"] == 0).flatten(1).float().mean(1)
    assert set(per_window.unique().tolist()) == {0.0, 1.0}  # a window is kept or gone, never in part
    assert 0.4 < float(per_window.mean()) < 0.6
    b = augment_batch(big, cfg, torch.Generator().manual_seed(3))
    assert torch.equal(a["mel"], b["mel"])
    kept = augment_batch(big, PolicyTrainConfig(mel_stripes=0), torch.Generator().manual_seed(3))
    assert torch.equal(kept["mel"], big["mel"])  # off by default: the paper's setting


@pytest.mark.parametrize("value", [-0.1, 1.5])
def test_mel_dropout_outside_0_1_is_a_config_error(value: float) -> None:
    with pytest.raises(ConfigError, match=rf"train.mel_dropout={value}: expected 0 to 1"):
        PolicyTrainConfig(mel_dropout=value)


def test_augmentation_off_returns_the_batch() -> None:
    batch = _batch()
    out = augment_batch(batch, PolicyTrainConfig(augment=False), torch.Generator())
    assert out is batch
