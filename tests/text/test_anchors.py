"""Text anchors: offline all-MiniLM-L6-v2, unit vectors, an on-disk cache keyed by model + prompts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tactilecli.errors import ConfigError
from tactilecli.text import anchors as anchors_mod
from tactilecli.text import embed_texts, model_dir


def test_model_ships_in_the_package() -> None:
    assert (model_dir() / "model.safetensors").is_file()


def test_embeddings_cached_and_reused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TACTILECLI_CACHE", str(tmp_path))
    texts = ["metal", "steel", "plastic", "metal"]
    e = embed_texts(texts)
    assert e.shape == (4, 384) and e.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(e[0], e[3])
    files = list((tmp_path / "anchors").glob("*.safetensors"))
    assert len(files) == 1
    # a second call reads the cache and never touches the model
    monkeypatch.setattr(anchors_mod, "_load_model", lambda: (_ for _ in ()).throw(AssertionError("model loaded")))
    np.testing.assert_array_equal(embed_texts(["plastic", "steel", "metal"]), e[[2, 1, 0]])
    # a damaged cache entry is recomputed, not trusted
    files[0].write_bytes(b"garbage")
    monkeypatch.undo()
    monkeypatch.setenv("TACTILECLI_CACHE", str(tmp_path))
    np.testing.assert_allclose(embed_texts(texts), e, atol=1e-6)


def test_language_geometry_survives() -> None:
    e = embed_texts(["steel", "metal", "plastic", "squishy", "deformable", "rigid"])
    assert e[0] @ e[1] > e[0] @ e[2]  # steel is nearer metal than plastic
    assert e[3] @ e[4] > e[3] @ e[5]  # squishy is nearer deformable than rigid


def test_bad_prompts() -> None:
    with pytest.raises(ConfigError, match="empty prompt list"):
        embed_texts([])
    with pytest.raises(ConfigError, match="empty or non-string"):
        embed_texts(["metal", "  "])
