from __future__ import annotations

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from tactilecli.errors import ConfigError
from tactilecli.policy.act.backbone import Cnn14Encoder, ResNet
from tactilecli.policy.act.configuration import ACTConfig
from tactilecli.policy.act.modeling import ContextACT, fourier_xyz, sine_position_2d

SMALL = dict(dim=32, n_heads=2, ff_dim=64, n_encoder_layers=1, n_decoder_layers=3, n_vae_encoder_layers=1,
             backbone_widths=(8, 8, 16, 16), backbone_stem=8, vibro_widths=(4, 8), vibro_dim=16,
             chunk_size=16, n_action_steps=8, n_object_tokens=2, image_size=(48, 64), dropout=0.0)


def _batch(cfg: ACTConfig, b: int = 3, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    h, w = cfg.image_size
    out = {
        "qpos": torch.rand(b, 8, generator=g) * 2 - 1,
        "ext": torch.rand(b, 3, h, w, generator=g),
        "wrist": torch.rand(b, 3, h, w, generator=g),
        "mel": torch.randn(b, cfg.n_mics, cfg.mel_bins, cfg.mel_frames, generator=g),
        "object_xyz": torch.rand(b, 3, generator=g) * 2 - 1,
        "context": torch.randn(b, cfg.context_dim, generator=g),
        "action": torch.rand(b, cfg.chunk_size, 8, generator=g) * 2 - 1,
        "action_is_pad": torch.zeros(b, cfg.chunk_size, dtype=torch.bool),
    }
    return out


@pytest.mark.parametrize(("context_dim", "use_position", "use_vibro"),
                         [(0, True, True), (12, False, True), (12, True, False), (384, True, True)])
def test_shapes_for_every_input_combination(context_dim: int, use_position: bool, use_vibro: bool) -> None:
    cfg = ACTConfig(**SMALL, context_dim=context_dim, use_position=use_position, use_vibro=use_vibro)
    model = ContextACT(cfg)
    batch = _batch(cfg)
    loss, parts = model(batch)
    assert loss.ndim == 0 and torch.isfinite(loss)
    assert set(parts) == {"l1", "kl"}
    assert model.predict_chunk(batch).shape == (3, cfg.chunk_size, 8)
    assert model.n_tokens == 3 + cfg.n_object_tokens + cfg.n_wrist_tokens + int(use_vibro)


def test_predict_chunk_is_the_eval_prediction_and_keeps_the_mode() -> None:
    cfg = ACTConfig(**{**SMALL, "dropout": 0.5}, context_dim=12)
    model = ContextACT(cfg)
    batch = _batch(cfg)
    assert model.training
    from_train = model.predict_chunk(batch)
    assert model.training and all(m.training for m in model.modules())  # switched back
    model.eval()
    from_eval = model.predict_chunk(batch)
    assert not any(m.training for m in model.modules())
    assert torch.equal(from_train, from_eval)  # dropout off and BatchNorm on its running stats in both
    assert torch.equal(from_eval, model.predict_chunk(batch))


def test_no_context_and_no_position_is_refused() -> None:
    with pytest.raises(ConfigError, match="no object to act on"):
        ContextACT(ACTConfig(**SMALL, context_dim=0, use_position=False))


def test_every_decoder_layer_shapes_the_output() -> None:
    """Against tonyzhaozh/act#25: perturbing the *last* decoder layer changes the prediction."""
    cfg = ACTConfig(**SMALL, context_dim=4)
    model = ContextACT(cfg).eval()
    batch = _batch(cfg)
    before = model.predict_chunk(batch)
    with torch.no_grad():
        for p in model.decoder.layers[-1].parameters():
            p.add_(0.5)
    assert not torch.allclose(before, model.predict_chunk(batch))
    model.train()
    loss, _ = model(batch)
    loss.backward()
    for layer in model.decoder.layers:
        assert layer.linear2.weight.grad is not None and layer.linear2.weight.grad.abs().sum() > 0


def test_context_changes_the_prediction() -> None:
    cfg = ACTConfig(**SMALL, context_dim=4)
    model = ContextACT(cfg).eval()
    batch = _batch(cfg)
    other = dict(batch, context=batch["context"] + 1.0)
    assert not torch.allclose(model.predict_chunk(batch), model.predict_chunk(other))


def test_padded_actions_do_not_enter_the_loss() -> None:
    cfg = ACTConfig(**SMALL, context_dim=4, use_vae=False)
    model = ContextACT(cfg).eval()  # eval: no dropout, so two passes are comparable
    batch = _batch(cfg)
    pad = torch.zeros_like(batch["action_is_pad"])
    pad[:, 10:] = True
    a = dict(batch, action_is_pad=pad)
    b = dict(a, action=a["action"].clone())
    b["action"][:, 10:] = 99.0
    assert torch.allclose(model(a)[0], model(b)[0])


@pytest.mark.slow
def test_training_steps_fit_a_batch() -> None:
    torch.manual_seed(0)
    cfg = ACTConfig(**SMALL, context_dim=4)
    model = ContextACT(cfg)
    batch = _batch(cfg, b=4)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    first = None
    for _ in range(40):
        loss, parts = model(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        first = parts["l1"] if first is None else first
    assert parts["l1"] < 0.6 * first


def test_prior_is_used_at_inference() -> None:
    cfg = ACTConfig(**SMALL, context_dim=4)
    model = ContextACT(cfg)
    batch = _batch(cfg)
    model.train()
    z, mu, logvar = model.encode_latent(batch)
    assert mu is not None and logvar is not None
    model.eval()
    z, mu, _ = model.encode_latent(batch)
    assert mu is None and torch.count_nonzero(z) == 0


@given(h=st.integers(32, 130), w=st.integers(32, 130), stages=st.integers(1, 4))
def test_resnet_feature_shape_matches_output(h: int, w: int, stages: int) -> None:
    net = ResNet(tuple([4] * stages), tuple([1] * stages), 4).eval()
    with torch.no_grad():
        out = net(torch.zeros(1, 3, h, w))
    assert out.shape[2:] == net.feature_shape(h, w)
    assert out.shape[1] == net.out_channels


def test_resnet18_layout_has_resnet18_size() -> None:
    net = ResNet((64, 128, 256, 512), (2, 2, 2, 2), 64)
    n = sum(p.numel() for p in net.parameters())
    assert n == 11_176_512  # torchvision resnet18 without fc (11,689,512 - 513,000)


def test_vibro_encoder_on_one_second_window() -> None:
    enc = Cnn14Encoder(2, (8, 16, 32), 256).eval()
    out = enc(torch.randn(5, 2, 64, 139))
    assert out.shape == (5, 256) and torch.all(out >= 0)


def test_position_encodings() -> None:
    pe = sine_position_2d(3, 4, 32)
    assert pe.shape == (12, 32) and torch.unique(pe, dim=0).shape[0] == 12
    f = fourier_xyz(torch.zeros(2, 3), 4)
    assert f.shape == (2, 3 + 24)
