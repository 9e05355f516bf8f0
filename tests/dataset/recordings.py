"""Build small, deterministic recordings with the toolkit's writer, with optional defects.

Used by tests/dataset, tests/cli_ingest and tests/features. Times: the recording starts at
T0_NS; audio, wrench and velocity start together unless told otherwise.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tactilecli.recording import RecordingWriter

T0_NS = 1_000 * 1_000_000_000
NS = 1_000_000_000


@dataclass
class Spec:
    duration_s: float = 2.0
    sample_rate: int = 44100
    channels: int = 2
    chunk: int = 1024
    rate_hz: float = 100.0
    seed: int = 0
    trial_id: str | None = "trial-0"
    labels: dict[str, str] = field(default_factory=lambda: {
        "object_id": "cup-0", "content": "liquid", "fill": "half", "material": "glass", "rigidity": "rigid"})
    eps: list[tuple[str, float, float]] = field(default_factory=lambda: [("swing", 0.5, 1.2), ("shake", 1.2, 1.9)])
    drop_chunks: tuple[int, ...] = ()
    dup_chunks: tuple[int, ...] = ()
    swap_chunks: tuple[int, ...] = ()     # chunk k is written after chunk k+1
    jitter_ns: int = 0                    # uniform +- stamp jitter on audio chunks
    wrench_nan_at: int | None = None      # message index whose fx is NaN
    wrench_back_at: int | None = None     # message index from which stamps jump back 1 s
    drop_wrench: tuple[int, int] | None = None  # [i0, i1) wrench messages left out
    compression: str = "zstd"
    no_velocity: bool = False             # leave out /franka/ee_velocity


def audio_signal(spec: Spec) -> np.ndarray:
    """int16 [shape=(n, channels)]: tones that change per EP, plus noise and a few taps."""
    rng = np.random.default_rng(spec.seed)
    n = int(round(spec.duration_s * spec.sample_rate))
    t = np.arange(n) / spec.sample_rate
    sig = np.zeros((n, spec.channels))
    for c in range(spec.channels):
        f = 300.0 * (c + 1) + 50 * spec.seed
        sig[:, c] = 0.2 * np.sin(2 * np.pi * f * t) + 0.03 * rng.standard_normal(n)
        for tap in rng.uniform(0, spec.duration_s, 4):
            i = int(tap * spec.sample_rate)
            sig[i:i + 200, c] += 0.5 * np.exp(-np.arange(min(200, n - i)) / 30.0)
    return np.clip(np.rint(sig * 32767), -32768, 32767).astype(np.int16)


def vector_signal(spec: Spec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamps int64 [m], wrench float64 [m, 6], twist float64 [m, 6]) at rate_hz."""
    m = int(round(spec.duration_s * spec.rate_hz))
    t = np.arange(m) / spec.rate_hz
    stamps = T0_NS + np.rint(t * NS).astype(np.int64)
    wrench = np.stack([np.sin(2 * np.pi * (k + 1) * 0.5 * t) * (k + 1) for k in range(6)], axis=1)
    twist = np.stack([np.cos(2 * np.pi * (k + 1) * 0.3 * t) * 0.1 for k in range(6)], axis=1)
    return stamps, wrench, twist


def write(path: Path, spec: Spec | None = None) -> Path:
    spec = spec or Spec()
    audio = audio_signal(spec)
    stamps, wrench, twist = vector_signal(spec)
    if spec.wrench_nan_at is not None:
        wrench[spec.wrench_nan_at, 0] = np.nan
    w_stamps = stamps.copy()
    if spec.wrench_back_at is not None:
        w_stamps[spec.wrench_back_at:] -= NS
    keep = np.ones(stamps.shape[0], dtype=bool)
    if spec.drop_wrench is not None:
        keep[spec.drop_wrench[0]:spec.drop_wrench[1]] = False
    rng = np.random.default_rng(spec.seed + 1000)
    with RecordingWriter(path, compression=spec.compression) as w:
        meta_obj = {k: v for k, v in spec.labels.items()}
        w.add_metadata("tactilecli.object", meta_obj)
        if spec.trial_id is not None:
            w.add_metadata("tactilecli.trial", {"trial_id": spec.trial_id, "driver": "test", "seed": str(spec.seed),
                                                "ep_schedule": json.dumps([e[0] for e in spec.eps])})
        w.write_audio_info(spec.sample_rate, spec.channels, t_ns=T0_NS)
        n_chunks = (audio.shape[0] + spec.chunk - 1) // spec.chunk
        order: list[int] = []
        k = 0
        while k < n_chunks:
            if k in spec.swap_chunks and k + 1 < n_chunks:
                order += [k + 1, k]
                k += 2
            else:
                order.append(k)
                k += 1
        # Streams interleaved in blocks of ~0.25 s, as a recorder writes them.
        block = int(0.25 * spec.sample_rate / spec.chunk) + 1
        wsel = np.flatnonzero(keep)
        for b0 in range(0, len(order), block):
            for k in order[b0:b0 + block]:
                if k in spec.drop_chunks:
                    continue
                t = T0_NS + (k * spec.chunk * NS + spec.sample_rate // 2) // spec.sample_rate
                if spec.jitter_ns:
                    t += int(rng.integers(-spec.jitter_ns, spec.jitter_ns + 1))
                data = audio[k * spec.chunk:(k + 1) * spec.chunk]
                w.write_audio(t, data)
                if k in spec.dup_chunks:
                    w.write_audio(t, data)
            t_lo = b0 * spec.chunk / spec.sample_rate
            t_hi = (b0 + block) * spec.chunk / spec.sample_rate if b0 + block < len(order) else np.inf
            tt = np.arange(stamps.shape[0]) / spec.rate_hz
            sel = (tt >= t_lo) & (tt < t_hi)
            ws = wsel[sel[wsel]]
            w.write_wrench_series(w_stamps[ws], wrench[ws, :3], wrench[ws, 3:])
            if not spec.no_velocity:
                w.write_twist_series(stamps[sel], twist[sel, :3], twist[sel, 3:])
        for idx, (ep, b, e) in enumerate(spec.eps):
            w.write_ep_event(T0_NS + int(b * NS), ep, "begin", idx, {"amplitude": 0.1})
            w.write_ep_event(T0_NS + int(e * NS), ep, "end", idx)
    return path
