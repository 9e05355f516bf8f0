"""Audio stitching and vector checks: properties over random drops, duplicates, swaps, jitter."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tactilecli.dataset.streams import check_vector, stitch_audio
from tactilecli.errors import RecordingError
from tactilecli.recording.types import AudioChunks, TimeSeries

SR = 44100
NS = 1_000_000_000
T0 = 5 * NS


def chunks_from(stream: np.ndarray, chunk: int, order: list[int], jitter: list[int] | None = None) -> AudioChunks:
    """AudioChunks holding chunks ``order`` (indices into the stream's chunk grid) in that log order."""
    stamps, parts = [], []
    for j, k in enumerate(order):
        stamps.append(T0 + (k * chunk * NS + SR // 2) // SR + (jitter[j] if jitter else 0))
        parts.append(stream[k * chunk:(k + 1) * chunk])
    offsets = np.concatenate([[0], np.cumsum([p.shape[0] for p in parts])]).astype(np.int64)
    samples = np.concatenate(parts) if parts else np.zeros((0, stream.shape[1]), np.int16)
    return AudioChunks(SR, stream.shape[1], np.asarray(stamps, np.int64), offsets, samples)


def test_clean_stream_round_trips() -> None:
    rng = np.random.default_rng(0)
    stream = rng.integers(-3000, 3000, (1024 * 20 + 100, 2)).astype(np.int16)
    out = stitch_audio(chunks_from(stream, 1024, list(range(21))), name="f.mcap", topic="/tactile/audio")
    np.testing.assert_array_equal(out.samples, stream)
    assert out.valid.all() and out.t0_ns == T0
    assert (out.report.gaps, out.report.duplicates, out.report.out_of_order) == (0, 0, 0)


@settings(max_examples=150)
@given(
    n_chunks=st.integers(2, 40),
    chunk=st.sampled_from([256, 1024, 1000]),
    data=st.data(),
)
def test_stitch_properties(n_chunks: int, chunk: int, data: st.DataObject) -> None:
    """Kept chunks land at their own place; dropped ones leave invalid zeros; nothing is stitched."""
    rng = np.random.default_rng(n_chunks * 7 + chunk)
    stream = rng.integers(1, 30000, (n_chunks * chunk, 1)).astype(np.int16)  # never 0: gaps are visible
    dropped = data.draw(st.sets(st.integers(1, n_chunks - 1), max_size=n_chunks // 2))
    kept = [k for k in range(n_chunks) if k not in dropped]
    dups = data.draw(st.sets(st.sampled_from(kept), max_size=3))
    order: list[int] = []
    for k in kept:
        order.append(k)
        if k in dups:
            order.append(k)
    swaps = data.draw(st.sets(st.integers(0, max(0, len(order) - 2)), max_size=3))
    for i in sorted(swaps):
        if i + 1 < len(order) and order[i] != order[i + 1]:
            order[i], order[i + 1] = order[i + 1], order[i]
    jitter_max = chunk * NS // SR // 4  # a quarter chunk: below the half-chunk tolerance
    per_chunk = {k: data.draw(st.integers(-jitter_max, jitter_max)) for k in kept}
    per_chunk[0] = 0
    jitter = [per_chunk[k] for k in order]  # a duplicate repeats its original's stamp
    out = stitch_audio(chunks_from(stream, chunk, order, jitter), name="f", topic="/a")
    last = max(kept)
    assert out.n_samples == (last + 1) * chunk
    expect_valid = np.zeros(out.n_samples, bool)
    for k in kept:
        expect_valid[k * chunk:(k + 1) * chunk] = True
    np.testing.assert_array_equal(out.valid, expect_valid)
    np.testing.assert_array_equal(out.samples[out.valid], stream[: out.n_samples][expect_valid])
    assert (out.samples[~out.valid] == 0).all()
    runs = sum(1 for k in range(1, last + 1) if k in dropped and (k - 1) not in dropped)
    assert out.report.gaps == runs
    assert out.report.duplicates == len(dups)
    assert out.report.gap_s == pytest.approx(sum(1 for k in dropped if k <= last) * chunk / SR)


def test_overlap_that_is_not_a_duplicate_is_dropped_and_counted() -> None:
    stream = np.arange(1, 4097, dtype=np.int16).reshape(-1, 1)
    ch = chunks_from(stream, 1024, [0, 1, 2, 3])
    stamps = ch.stamps_ns.copy()
    stamps[2] -= 700 * NS // SR  # chunk 2 claims to start 700 samples early
    out = stitch_audio(AudioChunks(SR, 1, stamps, ch.offsets, ch.samples), name="f", topic="/a")
    assert out.report.overlaps == 1 and out.report.gaps == 1
    assert not out.valid[2048:3072].any() and out.valid[3072:].all()


def test_audio_clock_jumping_back_is_an_error_naming_file_topic_time() -> None:
    stream = np.ones((1024 * 60, 1), np.int16)
    ch = chunks_from(stream, 1024, list(range(60)))
    stamps = ch.stamps_ns.copy()
    stamps[50:] -= 2 * NS
    with pytest.raises(RecordingError, match=r"rec\.mcap: timestamps on /tactile/audio jump backwards at t=1\.138 s"):
        stitch_audio(AudioChunks(SR, 1, stamps, ch.offsets, ch.samples), name="rec.mcap",
                     topic="/tactile/audio", origin_ns=T0)


def test_no_audio_samples() -> None:
    empty = AudioChunks(SR, 1, np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros((0, 1), np.int16))
    with pytest.raises(RecordingError, match="no audio samples on /a"):
        stitch_audio(empty, name="f", topic="/a")


def series(n: int = 300, rate: float = 100.0) -> TimeSeries:
    t = T0 + np.rint(np.arange(n) * NS / rate).astype(np.int64)
    vals = np.stack([np.arange(n) * 1.0 + k for k in range(6)], axis=1)
    return TimeSeries(t, vals, ("fx", "fy", "fz", "tx", "ty", "tz"))


def test_vector_nan_names_file_topic_time() -> None:
    s = series()
    s.values[123, 2] = np.nan
    with pytest.raises(RecordingError, match=r"rec\.mcap: wrench on /franka/ee_wrench holds nan in fz at t=1\.230 s"):
        check_vector(s, name="rec.mcap", role="wrench", topic="/franka/ee_wrench", origin_ns=T0)


def test_vector_jump_backwards_names_file_topic_time() -> None:
    s = series()
    s.stamps_ns[200:] -= NS
    with pytest.raises(RecordingError, match=r"rec\.mcap: timestamps on /w jump backwards at t=1\.990 s"):
        check_vector(s, name="rec.mcap", role="wrench", topic="/w", origin_ns=T0)


def test_vector_small_reorder_and_duplicates_are_repaired() -> None:
    s = series()
    st_ = s.stamps_ns.copy()
    st_[[10, 11]] = st_[[11, 10]]
    vals = s.values.copy()
    vals[[10, 11]] = vals[[11, 10]]
    st_ = np.insert(st_, 50, st_[50])
    vals = np.insert(vals, 50, vals[50], axis=0)
    v = check_vector(TimeSeries(st_, vals, s.columns), name="f", role="wrench", topic="/w")
    assert v.report.out_of_order == 1 and v.report.duplicates == 1
    np.testing.assert_array_equal(v.stamps_ns, s.stamps_ns)
    np.testing.assert_array_equal(v.values, s.values)


@settings(max_examples=100)
@given(times=st.lists(st.integers(-NS, 4 * NS), min_size=1, max_size=50),
       gap=st.tuples(st.integers(20, 200), st.integers(1, 50)))
def test_vector_sampling_is_linear_and_masks_gaps(times: list[int], gap: tuple[int, int]) -> None:
    s = series()
    keep = np.ones(300, bool)
    keep[gap[0]:gap[0] + gap[1]] = False
    v = check_vector(TimeSeries(s.stamps_ns[keep], s.values[keep], s.columns), name="f", role="wrench", topic="/w")
    t = T0 + np.asarray(times, np.int64)
    vals, ok = v.sample(t, max_gap_s=0.05)
    idx = (t - T0) / (NS / 100.0)  # the signal is linear in time: value = index + channel
    inside = (idx >= 0) & (idx <= 299)
    # Invalid outside the stream; valid inside unless the neighbours straddle a gap of > 50 ms.
    lo_keep = np.flatnonzero(keep)
    for j in range(t.shape[0]):
        if not inside[j]:
            assert not ok[j]
            continue
        hi = np.searchsorted(lo_keep, idx[j], side="left")
        exact = hi < lo_keep.shape[0] and lo_keep[hi] == idx[j]
        span = 0 if exact else (lo_keep[hi] - lo_keep[hi - 1])
        assert ok[j] == (exact or span <= 5)
        if ok[j]:
            np.testing.assert_allclose(vals[j], idx[j] + np.arange(6), atol=1e-3)
        else:
            assert (vals[j] == 0).all()
