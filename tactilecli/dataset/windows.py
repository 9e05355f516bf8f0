"""Windowing: where each window lies in the audio stream, its wrench/velocity sample times, its EP.

The paper (section 3.1, Appendix A) segments exploration into 0.5 s windows with 0.25 s hop and
synchronises force and velocity "with each vibrotactile frame using the frame end timestamp".
Here, with the audio stream starting at ``t0`` (its first sample):

- window k holds audio samples ``[a_k, a_k + n_audio)`` with ``a_k = round(k * hop_s * rate)``
  and ``n_audio = round(window_s * rate)`` (22 050 at 44.1 kHz);
- its start and end times are ``t0 + a_k / rate`` and ``t0 + (a_k + n_audio) / rate`` (the end
  is the instant after its last audio sample);
- its wrench and velocity rows are the streams linearly interpolated on a 100 Hz grid that ends
  at the window end: row j (of 50) is at ``end - (50 - j) / 100`` s, so the rows, like the
  audio samples, lie in [start, end) and the last one is the most recent before the end;
- its EP is the one whose [begin, end) interval holds the window's centre, else ``transit``;
- it is valid when every audio sample lies in a chunk (no gap) and every wrench and velocity row
  was interpolated between neighbours at most ``max_gap_s`` apart.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from tactilecli.errors import ConfigError
from tactilecli.labels import EP_ORDER, TRANSIT
from tactilecli.recording.types import EpEvent

__all__ = ["EpInterval", "WindowConfig", "WindowPlan", "ep_intervals", "label_windows", "plan_windows"]

_NS = 1_000_000_000


@dataclass(frozen=True)
class WindowConfig:
    """Window geometry. Times in seconds, rates in Hz."""

    window_s: float = 0.5
    hop_s: float = 0.25
    rate_hz: float = 100.0          # wrench/velocity grid
    max_gap_s: float = 0.05         # largest wrench/velocity message spacing still interpolated across

    def __post_init__(self) -> None:
        for key in ("window_s", "hop_s", "rate_hz", "max_gap_s"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"--{key.replace('_s', '').replace('_', '-')} {v!r} (expected a positive number)")
        if self.window_s > 60:
            raise ConfigError(f"--window {self.window_s} s (expected at most 60 s)")
        if math.floor(self.window_s * self.rate_hz + 1e-9) < 1:
            raise ConfigError(
                f"--window {self.window_s} s holds no {self.rate_hz:g} Hz wrench sample (expected >= {1 / self.rate_hz} s)"
            )

    def n_audio(self, sample_rate: int) -> int:
        return int(round(self.window_s * sample_rate))

    def hop_samples(self, sample_rate: int) -> float:
        return self.hop_s * sample_rate

    @property
    def n_vector(self) -> int:
        """Wrench/velocity rows per window (50 for 0.5 s at 100 Hz): as many as fit in the window."""
        return int(math.floor(self.window_s * self.rate_hz + 1e-9))

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class WindowPlan:
    """Where the windows of one trial lie.

    audio_start: int64 [shape=(n,)]  first audio sample index of each window.
    start_ns, end_ns: int64 [shape=(n,)]  window bounds on the recording clock.
    vector_ns: int64 [shape=(n, n_vector)]  wrench/velocity sample times.
    """

    n_audio: int
    audio_start: np.ndarray
    start_ns: np.ndarray
    end_ns: np.ndarray
    vector_ns: np.ndarray

    @property
    def n_windows(self) -> int:
        return int(self.audio_start.shape[0])


def plan_windows(n_samples: int, sample_rate: int, t0_ns: int, cfg: WindowConfig) -> WindowPlan:
    """Windows that fit in an audio stream of ``n_samples`` starting at ``t0_ns``."""
    n_audio = cfg.n_audio(sample_rate)
    hop = cfg.hop_samples(sample_rate)
    n = 0 if n_samples < n_audio else int(math.floor((n_samples - n_audio) / hop + 1e-9)) + 1
    k = np.arange(n, dtype=np.int64)
    a = np.rint(k * hop).astype(np.int64)
    a = a[a + n_audio <= n_samples]
    start_ns = t0_ns + np.rint(a * (_NS / sample_rate)).astype(np.int64)
    end_ns = t0_ns + np.rint((a + n_audio) * (_NS / sample_rate)).astype(np.int64)
    nv = cfg.n_vector
    back = np.rint((nv - np.arange(nv)) * (_NS / cfg.rate_hz)).astype(np.int64)
    vector_ns = end_ns[:, None] - back[None, :]
    return WindowPlan(n_audio=n_audio, audio_start=a, start_ns=start_ns, end_ns=end_ns, vector_ns=vector_ns)


@dataclass(frozen=True)
class EpInterval:
    begin_ns: int
    end_ns: int
    ep: str
    index: int


def ep_intervals(events: tuple[EpEvent, ...] | list[EpEvent], *, end_ns: int) -> tuple[list[EpInterval], list[str]]:
    """Pair begin/end events into intervals; returns (intervals sorted by begin, warnings).

    An EP name outside the toolkit's six is kept as given (a user's own procedure). A begin with
    no end (a recording cut short) runs to ``end_ns``; an end with no begin is ignored; both
    produce a warning.
    """
    warnings: list[str] = []
    known = {e.value for e in EP_ORDER}
    open_: dict[tuple[str, int], int] = {}
    out: list[EpInterval] = []
    for ev in sorted(events, key=lambda e: (e.t_ns, 0 if e.kind == "end" else 1)):
        key = (ev.ep, int(ev.index))
        if ev.kind == "begin":
            if key in open_:
                warnings.append(f"EP {ev.ep} #{ev.index} begins twice; the first begin is kept")
                continue
            open_[key] = int(ev.t_ns)
        elif ev.kind == "end":
            if key not in open_:
                warnings.append(f"EP {ev.ep} #{ev.index} ends without a begin; ignored")
                continue
            out.append(EpInterval(open_.pop(key), int(ev.t_ns), ev.ep, int(ev.index)))
    for (ep, idx), t in open_.items():
        warnings.append(f"EP {ep} #{idx} has no end event; labelled up to the end of the recording")
        out.append(EpInterval(t, int(end_ns), ep, idx))
    unknown = sorted({iv.ep for iv in out} - known - {TRANSIT})
    if unknown:
        warnings.append(f"EP names outside the toolkit's six kept as given: {', '.join(unknown)}")
    out.sort(key=lambda iv: (iv.begin_ns, iv.index))
    return out, warnings


def label_windows(centre_ns: np.ndarray, intervals: list[EpInterval]) -> tuple[np.ndarray, np.ndarray]:
    """EP name (object array of str) and EP index (int32, -1 for transit) per window centre.

    Where intervals overlap, the one that began last wins.
    """
    n = centre_ns.shape[0]
    eps = np.full(n, TRANSIT, dtype=object)
    idx = np.full(n, -1, dtype=np.int32)
    for iv in intervals:  # sorted by begin: later ones overwrite
        hit = (centre_ns >= iv.begin_ns) & (centre_ns < iv.end_ns)
        eps[hit] = iv.ep
        idx[hit] = iv.index
    return eps, idx
