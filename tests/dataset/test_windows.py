"""Window geometry and EP labels."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tactilecli.dataset.windows import WindowConfig, ep_intervals, label_windows, plan_windows
from tactilecli.errors import ConfigError
from tactilecli.recording.types import EpEvent

NS = 1_000_000_000


def test_paper_geometry() -> None:
    cfg = WindowConfig()
    plan = plan_windows(44100 * 3, 44100, 7 * NS, cfg)
    assert plan.n_audio == 22050 and cfg.n_vector == 50
    assert plan.n_windows == 11  # (3 - 0.5) / 0.25 + 1
    np.testing.assert_array_equal(plan.audio_start[:3], [0, 11025, 22050])
    assert plan.end_ns[0] == 7 * NS + NS // 2
    # wrench rows on a 100 Hz grid in [start, end): first at start, last 10 ms before the end.
    assert plan.vector_ns.shape == (11, 50)
    assert plan.vector_ns[0, 0] == plan.start_ns[0] and plan.vector_ns[0, -1] == plan.end_ns[0] - NS // 100
    np.testing.assert_array_equal(np.diff(plan.vector_ns, axis=1), NS // 100)


@settings(max_examples=200)
@given(n=st.integers(0, 200_000), sr=st.sampled_from([8000, 44100, 48000]),
       window=st.floats(0.05, 1.0), hop=st.floats(0.01, 1.0))
def test_plan_properties(n: int, sr: int, window: float, hop: float) -> None:
    cfg = WindowConfig(window_s=window, hop_s=hop)
    plan = plan_windows(n, sr, 0, cfg)
    na = plan.n_audio
    assert na == round(window * sr)
    if plan.n_windows:
        assert plan.audio_start[0] == 0
        assert (plan.audio_start + na <= n).all()
        assert (np.diff(plan.audio_start) > 0).all()
        np.testing.assert_allclose(np.diff(plan.audio_start), hop * sr, atol=1.0)
        assert (plan.vector_ns[:, -1] < plan.end_ns).all() and (plan.vector_ns[:, 0] >= plan.start_ns - 1).all()
    # Maximal: one more window would not fit.
    nxt = round(plan.n_windows * hop * sr)
    assert nxt + na > n


def test_ep_labels_by_window_centre() -> None:
    ev = (EpEvent(1 * NS, "swing", "begin", 0), EpEvent(2 * NS, "swing", "end", 0),
          EpEvent(2 * NS, "shake", "begin", 1), EpEvent(3 * NS, "shake", "end", 1),
          EpEvent(4 * NS, "tap_table", "begin", 2))
    iv, warn = ep_intervals(ev, end_ns=5 * NS)
    assert [(i.ep, i.begin_ns, i.end_ns) for i in iv] == [
        ("swing", NS, 2 * NS), ("shake", 2 * NS, 3 * NS), ("tap_table", 4 * NS, 5 * NS)]
    assert any("no end event" in w for w in warn)
    centres = np.array([0.5, 1.0, 1.99, 2.0, 3.0, 4.5]) * NS
    eps, idx = label_windows(centres.astype(np.int64), iv)
    assert list(eps) == ["transit", "swing", "swing", "shake", "transit", "tap_table"]
    assert list(idx) == [-1, 0, 0, 1, -1, 2]


def test_unpaired_and_unknown_events_warn() -> None:
    ev = (EpEvent(1 * NS, "poke", "begin", 0), EpEvent(2 * NS, "poke", "end", 0), EpEvent(3 * NS, "slide", "end", 1))
    iv, warn = ep_intervals(ev, end_ns=5 * NS)
    assert [i.ep for i in iv] == ["poke"]
    assert any("ends without a begin" in w for w in warn) and any("poke" in w for w in warn)


@pytest.mark.parametrize(("kw", "match"), [({"window_s": 0.0}, "--window 0.0"), ({"hop_s": -1}, "--hop -1"),
                                          ({"window_s": float("nan")}, "--window nan"),
                                          ({"window_s": 0.001}, "holds no 100 Hz")])
def test_bad_window_config(kw: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        WindowConfig(**kw)
