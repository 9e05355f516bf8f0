"""Streaming moments equal numpy's over the whole data, in any batch order; normalise round-trips."""

from __future__ import annotations

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from tactilecli.features.stats import Moments, denormalise, normalise


@settings(max_examples=60)
@given(sizes=st.lists(st.integers(0, 40), min_size=1, max_size=8), seed=st.integers(0, 100))
def test_merge_equals_whole(sizes: list[int], seed: int) -> None:
    rng = np.random.default_rng(seed)
    parts = [rng.normal(3.0, 2.0, (n, 50, 6)) for n in sizes]
    whole = np.concatenate(parts)
    m = Moments(6)
    for p in parts:
        m.update(p, axis=-1)
    if whole.shape[0] == 0:
        assert m.count == 0 and m.to_dict()["std"] == [1.0] * 6
        return
    np.testing.assert_allclose(m.mean, whole.reshape(-1, 6).mean(0), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(m.std, whole.reshape(-1, 6).std(0), rtol=1e-9, atol=1e-9)
    # Through JSON-able state (how workers report) and merge in reverse order: the same.
    r = Moments(6)
    for p in reversed(parts):
        q = Moments(6)
        q.update(p, axis=-1)
        r.merge(Moments.from_state(q.state()))
    np.testing.assert_allclose(r.mean, m.mean, atol=1e-9)


def test_scalar_and_normalise_round_trip() -> None:
    rng = np.random.default_rng(0)
    mel = rng.normal(-40, 12, (5, 2, 64, 69)).astype(np.float32)
    m = Moments(1)
    m.update(mel)
    stats = m.to_dict(scalar=True)
    assert abs(stats["mean"] - mel.mean()) < 1e-3 and abs(stats["std"] - mel.std()) < 1e-3
    z = normalise(mel, stats, channel_axis=None)
    assert abs(float(z.mean())) < 1e-4 and abs(float(z.std()) - 1) < 1e-4
    np.testing.assert_allclose(denormalise(z, stats, channel_axis=None), mel, atol=1e-3)
    w = rng.normal(0, [1, 2, 3, 4, 5, 6], (100, 50, 6))
    mw = Moments(6)
    mw.update(w, axis=-1)
    t = normalise(torch.from_numpy(w).float(), mw.to_dict())
    assert isinstance(t, torch.Tensor) and t.dtype == torch.float32
    np.testing.assert_allclose(t.reshape(-1, 6).std(0).numpy(), 1.0, atol=1e-3)


def test_constant_channel_does_not_divide_by_zero() -> None:
    m = Moments(3)
    m.update(np.ones((10, 3)), axis=-1)
    z = normalise(np.ones((4, 3)), m.to_dict())
    assert np.isfinite(z).all() and (z == 0).all()
