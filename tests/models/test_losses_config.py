"""Triplet loss against text anchors, the CE baseline's loss, and configuration errors."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from tactilecli.errors import ConfigError
from tactilecli.labels import AXES, AXIS_CLASSES
from tactilecli.models import ModelConfig, ce_loss, text_projection, triplet_loss


def _anchors(d: int = 8) -> dict[str, torch.Tensor]:
    eye = torch.eye(d)
    out, start = {}, 0
    for a in AXES:
        c = len(AXIS_CLASSES[a])
        out[a] = eye[start : start + c]
        start = (start + c) % (d - 4)
    return out


def test_triplet_zero_when_objects_sit_on_their_anchors() -> None:
    anchors = {a: torch.eye(4)[: len(AXIS_CLASSES[a])] for a in AXES}
    labels = torch.tensor([[0, 0, 0, 0], [1, 1, 1, 1]])
    # each axis separately: an object exactly at its class anchor, the other at another anchor
    for i, a in enumerate(AXES):
        emb = anchors[a][labels[:, i]]
        loss, _ = triplet_loss(emb, {b: anchors[a] for b in AXES}, labels, margin=0.2)
        assert float(loss) == pytest.approx(0.0)


def test_triplet_positive_and_differentiable_when_mixed() -> None:
    torch.manual_seed(0)
    emb = F.normalize(torch.randn(6, 8), dim=1).requires_grad_(True)
    labels = torch.tensor([[i % 4, i % 3, i % 3, i % 2] for i in range(6)])
    anchors = {a: F.normalize(torch.randn(len(AXIS_CLASSES[a]), 8), dim=1) for a in AXES}
    loss, parts = triplet_loss(emb, anchors, labels, margin=0.2)
    assert float(loss.detach()) > 0 and set(parts) == set(AXES)
    loss.backward()
    assert emb.grad is not None and emb.grad.abs().sum() > 0
    loss2, _ = triplet_loss(emb, anchors, labels, margin=0.2, object_anchored=True)
    assert float(loss2.detach()) > float(loss.detach())


def test_triplet_with_one_class_in_batch_is_zero_not_nan() -> None:
    emb = F.normalize(torch.randn(3, 8), dim=1)
    labels = torch.zeros(3, 4, dtype=torch.long)
    loss, _ = triplet_loss(emb, _anchors(), labels)
    assert float(loss) == 0.0


def test_ce_loss_sums_axes() -> None:
    logits = {a: torch.zeros(2, len(AXIS_CLASSES[a])) for a in AXES}
    loss, parts = ce_loss(logits, torch.zeros(2, 4, dtype=torch.long))
    expected = sum(torch.log(torch.tensor(float(len(AXIS_CLASSES[a])))) for a in AXES)
    assert float(loss) == pytest.approx(float(expected), rel=1e-5)


def test_text_projection_keeps_geometry() -> None:
    p = text_projection(256, 384, 0)
    torch.testing.assert_close(p @ p.T, torch.eye(256), atol=1e-5, rtol=0)
    assert torch.equal(p, text_projection(256, 384, 0))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"modalities": ("vibro", "audio")}, "model.modalities"),
        ({"modalities": ()}, "model.modalities"),
        ({"selection": "max"}, "model.selection 'max'"),
        ({"head": "svm"}, "model.head 'svm'"),
        ({"norm": "layer"}, "model.norm 'layer'"),
        ({"k": 0}, "model.k 0"),
        ({"cnn_kernel": 4}, "model.cnn_kernel 4"),
        ({"cnn_widths": (8, 8, 8, 8, 8, 8, 8)}, "too many"),
        ({"selection": "mean_all", "nograd_unselected": True, "norm": "group"}, "applies to model.selection 'topk'"),
        ({"d_obj": 0}, "model.d_obj 0"),
    ],
)
def test_config_errors(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ModelConfig(**kwargs)


def test_config_json_round_trip_and_unknown_key() -> None:
    c = ModelConfig(cnn_widths=(8, 16), norm="group", nograd_unselected=True)
    assert ModelConfig.from_dict(c.to_dict()) == c
    with pytest.raises(ConfigError, match="unknown key"):
        ModelConfig.from_dict({**c.to_dict(), "dropout": 0.1})


def test_norm_none_is_a_bias_only_block() -> None:
    """norm 'none': no normalisation layer, a learned per-channel bias; a louder copy of a window
    gives a different token, and the config accepts it with the no-grad path (per-sample)."""
    from torch import nn

    from tactilecli.models.encoders import Cnn6Encoder

    torch.manual_seed(0)
    enc = Cnn6Encoder(n_mics=2, widths=(4, 8), kernel=5, norm="none", d_token=8)
    assert not any(isinstance(m, (nn.GroupNorm, nn.BatchNorm2d)) for m in enc.modules())
    x = torch.randn(2, 2, 64, 69)
    a = enc(x)
    assert a.shape == (2, 8) and not torch.allclose(a, enc(x + 3.0))
    a.sum().backward()
    assert enc.blocks[0].norm.bias.grad is not None
    assert ModelConfig(norm="none", nograd_unselected=True).norm == "none"


def test_band_encoder_reads_band_peaks_and_levels() -> None:
    """vibro_encoder 'bands': per-band max and mean over frames -> MLP; a transient peak in one
    band changes the token, a permutation of frames does not; unknown encoders are refused."""
    from tactilecli.models.encoders import BandEncoder
    from tactilecli.models.model import TactileRepModel

    torch.manual_seed(0)
    enc = BandEncoder(n_mics=2, n_mels=64, hidden=32, d_token=16)
    x = torch.randn(3, 2, 64, 69)
    a = enc(x)
    assert a.shape == (3, 16)
    assert torch.allclose(a, enc(x[..., torch.randperm(69)]), atol=1e-6)  # order of frames is pooled away
    peak = x.clone()
    peak[:, 0, 10, 5] += 20.0
    assert not torch.allclose(a, enc(peak))
    m = TactileRepModel(ModelConfig(modalities=("vibro",), vibro_encoder="bands", d_token=16, d_hidden=16, d_obj=8, k=2))
    assert isinstance(m.encoders["vibro"], BandEncoder)
    with pytest.raises(ConfigError, match="model.vibro_encoder 'rnn': expected one of cnn, bands"):
        ModelConfig(vibro_encoder="rnn")
