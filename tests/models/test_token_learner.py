"""The token learner: hard top-K forward, soft straight-through backward, and the no-grad path."""

from __future__ import annotations

import pytest
import torch

from tactilecli.models import ModelConfig, TactileRepModel
from tactilecli.models import selection as sel

TINY = dict(cnn_widths=(4, 8), d_token=16, d_hidden=16, d_obj=16, mlp_hidden=16, k=5, norm="group")


def _batch(b: int = 3, t: int = 7, n_mics: int = 2, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    lengths = [t - i for i in range(b)]
    n = sum(lengths)
    valid = torch.zeros(b, t, dtype=torch.bool)
    ep = torch.full((b, t), -1, dtype=torch.long)
    for i, n_i in enumerate(lengths):
        valid[i, :n_i] = True
        ep[i, :n_i] = torch.arange(n_i) % 6
    return {
        "mel": torch.randn(n, n_mics, 64, 69, generator=g),
        "wrench": torch.randn(n, 50, 6, generator=g),
        "velocity": torch.randn(n, 50, 3, generator=g),
        "win_trial": torch.repeat_interleave(torch.arange(b), torch.tensor(lengths)),
        "win_pos": torch.cat([torch.arange(n_i) for n_i in lengths]),
        "window_valid": valid,
        "ep": ep,
        "end_s": torch.zeros(b, t),
        "labels": torch.zeros(b, 4, dtype=torch.long),
    }


def test_unselected_scores_receive_gradient() -> None:
    torch.manual_seed(0)
    scores = torch.randn(2, 10, requires_grad=True)
    h = torch.randn(2, 10, 4)
    valid = torch.ones(2, 10, dtype=torch.bool)
    tl = sel.TopK(4, k=3)
    idx, ok = sel.topk_indices(scores, valid, 3)
    feat = tl.select(h, scores, valid, idx, ok)
    (feat * torch.randn_like(feat)).sum().backward()
    grad = scores.grad
    assert grad is not None
    unselected = torch.ones(2, 10, dtype=torch.bool)
    unselected.scatter_(1, idx, False)
    assert (grad[unselected].abs() > 0).all(), "every unselected token's score must get a gradient"


def test_forward_mask_is_exactly_hard_and_sums_to_k() -> None:
    scores = torch.tensor([[0.1, 3.0, -1.0, 2.0, 0.5]], requires_grad=True)
    valid = torch.ones(1, 5, dtype=torch.bool)
    idx, ok = sel.topk_indices(scores, valid, 3)
    assert idx.tolist() == [[1, 3, 4]]  # decreasing score
    m = sel.straight_through_mask(scores, valid, idx, 3)
    assert torch.equal(m.detach(), torch.ones(1, 3))
    soft = 3 * torch.softmax(scores, 1)
    assert float(soft.sum()) == pytest.approx(3.0)


def test_fewer_tokens_than_k_and_invalid_tokens_never_selected() -> None:
    scores = torch.tensor([[5.0, 4.0, 3.0, 2.0]])
    valid = torch.tensor([[False, True, True, False]])
    idx, ok = sel.topk_indices(scores, valid, 6)
    assert idx.shape == (1, 6)
    assert idx[0, :2].tolist() == [1, 2]
    assert ok.tolist() == [[True, True, False, False, False, False]]


def test_model_topk_selects_from_valid_windows_only() -> None:
    model = TactileRepModel(ModelConfig(**TINY)).eval()
    batch = _batch()
    with torch.no_grad():
        out = model(batch)
    assert out.embedding.shape == (3, 16)
    torch.testing.assert_close(out.embedding.norm(dim=1), torch.ones(3))
    t = batch["window_valid"].shape[1]
    for i in range(3):
        pos = out.idx[i] % t
        assert batch["window_valid"][i, pos].all()
        sc = out.scores[i, out.idx[i]]
        assert (sc[:-1] >= sc[1:]).all()


def test_nograd_path_matches_full_path_and_trains_encoder_through_selected() -> None:
    torch.manual_seed(0)
    full = TactileRepModel(ModelConfig(**TINY, nograd_unselected=False)).train()
    fast = TactileRepModel(ModelConfig(**TINY, nograd_unselected=True)).train()
    fast.load_state_dict(full.state_dict())
    batch = _batch()
    a, b = full(batch), fast(batch)
    torch.testing.assert_close(a.embedding, b.embedding, rtol=1e-4, atol=1e-5)
    assert torch.equal(a.idx, b.idx)
    target = torch.randn_like(a.embedding)
    (a.embedding * target).sum().backward()
    (b.embedding * target).sum().backward()
    ga = dict(full.named_parameters())
    t = batch["window_valid"].shape[1]
    picked = {fast.config.modalities[int(m)] for m in (b.idx // t)[b.ok].unique()}
    assert picked
    for name, p in fast.named_parameters():
        if name.startswith(("fuse", "topk", "project")):
            # the scorer and the projections see every token in both paths
            torch.testing.assert_close(p.grad, ga[name].grad, rtol=1e-3, atol=1e-5)
        if name.startswith("encoders."):
            # an encoder learns through its selected tokens only (the no-grad trade-off)
            has = p.grad is not None and bool(p.grad.abs().sum() > 0)
            assert has == (name.split(".")[1] in picked), name
            assert (ga[name].grad is not None) and bool(ga[name].grad.abs().sum() > 0), name


def test_batchnorm_with_nograd_is_refused() -> None:
    from tactilecli.errors import ConfigError

    with pytest.raises(ConfigError, match="nograd_unselected needs a per-sample norm"):
        ModelConfig(norm="batch", nograd_unselected=True)


@pytest.mark.parametrize("selection", ["mean_all", "attention_all", "random_per_ep", "mean_per_ep", "topk"])
@pytest.mark.parametrize("modalities", [("vibro",), ("vibro", "force"), ("vibro", "force", "velocity")])
def test_every_variant_embeds_and_backpropagates(selection: str, modalities: tuple[str, ...]) -> None:
    model = TactileRepModel(ModelConfig(**{**TINY, "selection": selection, "modalities": modalities})).train()
    out = model(_batch(), generator=torch.Generator().manual_seed(1))
    assert out.embedding.shape == (3, 16)
    out.embedding.sum().backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.encoders["vibro"].parameters())


def test_ce_head_gives_logits_per_axis() -> None:
    model = TactileRepModel(ModelConfig(**TINY, head="ce")).eval()
    out = model(_batch())
    assert {k: v.shape for k, v in out.logits.items()} == {
        "content": (3, 4), "fill": (3, 3), "material": (3, 3), "rigidity": (3, 2)}


def test_mean_per_ep_and_random_per_ep_respect_eps() -> None:
    h = torch.arange(12, dtype=torch.float32).view(1, 12, 1)
    ep = torch.tensor([[0, 0, 1, 1, 1, 2, -1, 3, 4, 5, 5, 5]])
    valid = torch.ones(1, 12, dtype=torch.bool)
    m = sel.mean_per_ep(h, valid, ep).view(6)
    assert m.tolist() == [0.5, 3.0, 5.0, 7.0, 8.0, 10.0]
    r = sel.random_per_ep(h, valid, ep, 2, torch.Generator().manual_seed(0)).view(6, 2)
    members = {0: {0, 1}, 1: {2, 3, 4}, 2: {5}, 3: {7}, 4: {8}, 5: {9, 10, 11}}
    for e, allowed in members.items():
        picked = [int(v) for v in r[e] if v != 0 or 0 in allowed]
        assert set(picked) <= allowed | {0}
    assert r[2, 1] == 0  # EP 2 has one token: the second slot stays empty


def test_modality_quota_and_selection_noise() -> None:
    cfg = ModelConfig(**{**TINY, "k": 6}, modality_quota=True)
    model = TactileRepModel(cfg).eval()
    batch = _batch()
    with torch.no_grad():
        out = model(batch)
    t = batch["window_valid"].shape[1]
    for i in range(3):
        assert torch.bincount(out.idx[i] // t, minlength=3).tolist() == [2, 2, 2]
        sc = out.scores[i, out.idx[i]]
        assert (sc[:-1] >= sc[1:]).all()
    with pytest.raises(Exception, match="not divisible"):
        ModelConfig(**{**TINY, "k": 5}, modality_quota=True)
    noisy = TactileRepModel(ModelConfig(**TINY, select_noise=5.0)).train()
    picks = {tuple(noisy(batch, generator=torch.Generator().manual_seed(s)).idx[0].tolist()) for s in range(4)}
    assert len(picks) > 1  # training draws differ with the noise
    noisy.eval()
    with torch.no_grad():
        a, b = noisy(batch).idx, noisy(batch).idx
    assert torch.equal(a, b)  # no noise at inference


def test_noise_scale_zero_selects_like_inference() -> None:
    """The annealed end of training (noise_scale 0) chooses exactly the inference top-K."""
    batch = _batch()
    noisy = TactileRepModel(ModelConfig(**TINY, select_noise=5.0))
    noisy.eval()
    with torch.no_grad():
        ref = noisy(batch).idx
    noisy.train()
    noisy.noise_scale = 0.0
    for s in range(3):
        assert torch.equal(noisy(batch, generator=torch.Generator().manual_seed(s)).idx, ref)


def test_ep_quota_takes_k_over_6_per_ep_in_ep_order() -> None:
    cfg = ModelConfig(**{**TINY, "k": 12}, ep_quota=True, modalities=("vibro", "force"))
    model = TactileRepModel(cfg).eval()
    batch = _batch(b=2, t=24)
    with torch.no_grad():
        out = model(batch)
    ep_of = batch["ep"].repeat(1, 2)
    for i in range(2):
        eps = ep_of[i, out.idx[i]]
        assert eps.tolist() == [e for e in range(6) for _ in range(2)]  # 2 per EP, EP order
        sc = out.scores[i, out.idx[i]].view(6, 2)
        assert (sc[:, 0] >= sc[:, 1]).all()  # decreasing score within an EP
        for e in range(6):  # and they are that EP's best two valid tokens
            cand = out.scores[i][(ep_of[i] == e) & batch["window_valid"][i].repeat(2)]
            torch.testing.assert_close(sc[e], cand.sort(descending=True).values[:2])
    assert out.idx.shape == (2, 12) and bool(out.ok.all())
    # the no-grad training path chooses the same tokens
    fast = TactileRepModel(ModelConfig(**{**TINY, "k": 12}, ep_quota=True, modalities=("vibro", "force"),
                                       nograd_unselected=True)).train()
    fast.load_state_dict(model.state_dict())
    assert torch.equal(fast(batch).idx, out.idx)
    with pytest.raises(Exception, match="multiple of the 6 EPs"):
        ModelConfig(**{**TINY, "k": 5}, ep_quota=True)


def test_shared_slot_projection_ignores_rank_order() -> None:
    """``shared``: the feature is the same map of every selected token, summed: permuting the
    slots leaves the embedding unchanged; ``flatten`` (the paper) gives each rank its own weights."""
    torch.manual_seed(0)
    for mode, invariant in (("shared", True), ("flatten", False)):
        model = TactileRepModel(ModelConfig(**TINY, slot_projection=mode)).eval()
        feat = torch.randn(2, model.topk.k * 16)
        perm = feat.view(2, model.topk.k, 16).flip(1).reshape(2, -1)
        a, _ = model._finish(feat)
        b, _ = model._finish(perm)
        assert torch.allclose(a, b, atol=1e-6) == invariant, mode
    assert TactileRepModel(ModelConfig(**TINY, slot_projection="shared")).project.in_features == 16
    with pytest.raises(Exception, match="slot_projection"):
        ModelConfig(**TINY, slot_projection="mean")


def test_per_ep_slot_projection_sums_within_each_ep() -> None:
    """``per_ep``: the K/6 selected tokens of an EP are summed, so their order inside the EP does
    not matter, while moving a token to another EP's group does."""
    torch.manual_seed(0)
    model = TactileRepModel(ModelConfig(**{**TINY, "k": 12}, ep_quota=True, slot_projection="per_ep")).eval()
    assert model.project.in_features == 6 * 16
    feat = torch.randn(2, 12 * 16)
    grouped = feat.view(2, 6, 2, 16)
    within = grouped.flip(2).reshape(2, -1)
    across = grouped.roll(1, dims=1).reshape(2, -1)
    a, _ = model._finish(feat)
    assert torch.allclose(a, model._finish(within)[0], atol=1e-6)
    assert not torch.allclose(a, model._finish(across)[0], atol=1e-3)
    batch = _batch(b=2, t=24)
    out = model(batch)
    out.embedding.sum().backward()  # trains end to end
    assert model.topk.score.weight.grad is not None
    with pytest.raises(Exception, match="needs model.ep_quota"):
        ModelConfig(**TINY, slot_projection="per_ep")


def test_token_norm_off_keeps_each_tokens_level() -> None:
    on = TactileRepModel(ModelConfig(**TINY)).eval()
    off = TactileRepModel(ModelConfig(**TINY, token_norm=False)).eval()
    off.load_state_dict(on.state_dict(), strict=False)
    batch = _batch()
    with torch.no_grad():
        a = on.encode_windows(batch, "vibro")
        b = off.encode_windows(batch, "vibro")
    torch.testing.assert_close(a.mean(-1), torch.zeros_like(a.mean(-1)), atol=1e-5, rtol=0)  # LayerNorm-ed
    assert not torch.allclose(b.mean(-1), torch.zeros_like(b.mean(-1)), atol=1e-3)  # raw encoder output


def test_mean_max_per_ep_pools_each_ep_by_mean_and_max() -> None:
    h = torch.tensor([[[1.0, 0.0], [3.0, -2.0], [5.0, 1.0], [7.0, 7.0]]])  # (1, 4, 2)
    valid = torch.tensor([[True, True, True, False]])
    ep = torch.tensor([[0, 0, 2, 0]])  # the last token is invalid; EP 1 and 3-5 are absent
    mx = sel.max_per_ep(h, valid, ep).view(6, 2)
    assert mx[0].tolist() == [3.0, 0.0] and mx[2].tolist() == [5.0, 1.0] and mx[1].tolist() == [0.0, 0.0]
    model = TactileRepModel(ModelConfig(**TINY, selection="mean_max_per_ep")).eval()
    assert model.project.in_features == 2 * 6 * 16
    out = model(_batch())
    out.embedding.sum().backward()
    assert out.embedding.shape == (3, 16) and model.fuse.weight.grad is not None
