"""Live decoding during a capture: a causal top-K token buffer and the current property estimate.

:class:`LiveDecoder` is a capture observer (``capture(..., observers=[decoder])``): it receives
every message as the session writes it, cuts the same 0.5 s / 0.25 s windows that ``ingest``
cuts (audio from the first audio sample; wrench and velocity interpolated on the 100 Hz grid
that ends at each window's end; :mod:`tactilecli.dataset.windows`), computes the log-mel
features, normalises with the run's statistics and encodes each window's tokens with the run's
encoders as soon as the window is complete.

For a top-K model it keeps only the K highest-scoring tokens seen so far: the top K of a prefix
is the top K of (the previous top K + the new tokens), so the buffer equals the streaming decode
of ``tactilecli decode --stream`` (``tactilecli.train.predict.predict_prefixes``) at every
window end, without keeping the trial. Pooling baselines (mean, attention, per-EP) keep every
token. Every ``every_s`` of stream time the decoder prints the current estimate (class per axis,
with its cosine margin over the runner-up) and appends it to :attr:`estimates`.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tactilecli.errors import ModelError
from tactilecli.labels import AXES, AXIS_CLASSES, EP_ORDER

__all__ = ["Estimate", "LiveDecoder"]

_NS = 1_000_000_000
_EP_INDEX = {e.value: i for i, e in enumerate(EP_ORDER)}


@dataclass(frozen=True)
class Estimate:
    """The property estimate after the windows ending by ``t_s`` (seconds from the first audio)."""

    t_s: float
    n_windows: int
    pred: dict[str, str]
    margin: dict[str, float]

    def line(self) -> str:
        parts = "  ".join(f"{a}={self.pred[a]} ({self.margin[a]:+.2f})" for a in AXES)
        return f"t={self.t_s:7.2f} s  windows={self.n_windows:4d}  {parts}"


class LiveDecoder:
    """Capture observer ``(topic, t_ns, payload)`` that decodes object properties as windows arrive.

    ``run``: a representation run folder (``train-rep --out``) or a loaded run. ``every_s``:
    stream seconds between printed estimates. ``emit``: where lines go (default: stderr).
    """

    def __init__(self, run: Any, *, every_s: float = 5.0, emit: Callable[[str], None] | None = None) -> None:
        import torch

        from tactilecli.dataset.windows import WindowConfig
        from tactilecli.features.logmel import LogMel, LogMelConfig
        from tactilecli.train.checkpoint import LoadedRun, load_run

        self._torch = torch
        self.run = run if isinstance(run, LoadedRun) else load_run(os.fspath(run))
        self.model = self.run.model
        self.model.eval()
        self.every_s = float(every_s)
        if not self.every_s > 0:
            raise ModelError(f"--decode-every {every_s!r} (expected a positive number of seconds)")
        self.emit = emit or _stderr
        self.wcfg = WindowConfig()
        self._LogMel, self._LogMelConfig = LogMel, LogMelConfig
        self._lm: Any = None
        self.sample_rate: int | None = None
        self.channels: int | None = None
        self._audio: list[np.ndarray] = []
        self._audio_n = 0  # samples received
        self._audio_drop = 0  # samples dropped from the front of the buffer
        self._t0_ns: int | None = None
        self._wrench: list[tuple[int, np.ndarray]] = []
        self._k_frame = False  # a stiffness-frame wrench has been seen: the base-frame one is ignored
        self._vel: list[tuple[int, np.ndarray]] = []
        self._intervals: list[list[Any]] = []  # [begin_ns, end_ns | None, ep]
        self._k = 0  # next window index
        self._h: Any = None  # buffered fused tokens (1, L, d_hidden)
        self._ep: list[int] = []
        self._next_print_s = self.every_s
        self.estimates: list[Estimate] = []
        self.n_windows = 0

    # -- observer -----------------------------------------------------------------------------

    def __call__(self, topic: str, t_ns: int, payload: Any) -> None:
        if topic.endswith("/audio") and isinstance(payload, np.ndarray):
            self._on_audio(int(t_ns), payload)
        elif topic.endswith("/ee_wrench_k") or (topic.endswith("/ee_wrench") and not self._k_frame):
            if topic.endswith("_k") and not self._k_frame:  # the stiffness frame, as ingest reads it
                self._k_frame = True
                self._wrench.clear()
            self._wrench.append((int(t_ns), np.asarray([*payload["force"], *payload["torque"]], dtype=np.float64)))
        elif topic.endswith("/ee_velocity"):
            self._vel.append((int(t_ns), np.asarray(payload["linear"], dtype=np.float64)))
        elif topic.endswith("/ep_event"):
            if payload["kind"] == "begin":
                self._intervals.append([int(t_ns), None, str(payload["ep"])])
            else:
                for iv in reversed(self._intervals):
                    if iv[2] == payload["ep"] and iv[1] is None:
                        iv[1] = int(t_ns)
                        break

    def finish(self) -> Estimate | None:
        """Decode once more at the end of the capture (the trial's final estimate)."""
        self._process()
        if self.n_windows == 0:
            return None
        est = self._decode()
        self.estimates.append(est)
        self.emit("final " + est.line())
        return est

    # -- windows ------------------------------------------------------------------------------

    def _on_audio(self, t_ns: int, samples: np.ndarray) -> None:
        if self._t0_ns is None:
            self._t0_ns = t_ns
            self.channels = int(samples.shape[1])
            if self.channels != self.model.config.n_mics:
                raise ModelError(
                    f"--decode {self.run.path}: trained on {self.model.config.n_mics} microphone(s), "
                    f"the capture has {self.channels}"
                )
        self._audio.append(np.asarray(samples, dtype=np.int16))
        self._audio_n += int(samples.shape[0])
        self._process()

    def _rate(self) -> int:
        if self.sample_rate is None:
            # audio stamps carry the rate implicitly: the recording's audio_info is 44.1 kHz by contract
            self.sample_rate = 44100
            self._lm = self._LogMel(self._LogMelConfig(sample_rate=self.sample_rate))
        return self.sample_rate

    def _process(self) -> None:
        if self._t0_ns is None:
            return
        sr = self._rate()
        n_audio = self.wcfg.n_audio(sr)
        hop = self.wcfg.hop_samples(sr)
        while True:
            a = int(np.rint(self._k * hop))
            if a + n_audio > self._audio_n:
                return
            end_ns = self._t0_ns + int(np.rint((a + n_audio) * (_NS / sr)))
            nv = self.wcfg.n_vector
            times = end_ns - np.rint((nv - np.arange(nv)) * (_NS / self.wcfg.rate_hz)).astype(np.int64)
            if not self._wrench or not self._vel or self._wrench[-1][0] < times[-1] or self._vel[-1][0] < times[-1]:
                return  # the window's last wrench/velocity row has not arrived yet
            self._window(a, n_audio, end_ns, times)
            self._k += 1

    def _series(self, rows: list[tuple[int, np.ndarray]], times: np.ndarray) -> np.ndarray:
        st = np.array([t for t, _ in rows], dtype=np.int64)
        vals = np.stack([v for _, v in rows])
        out = np.stack([np.interp(times, st, vals[:, j]) for j in range(vals.shape[1])], axis=1)
        # keep what later windows can still need (one window back)
        keep_from = np.searchsorted(st, times[0] - _NS, side="left")
        del rows[: max(0, keep_from - 1)]
        return out.astype(np.float32)

    def _window(self, a: int, n_audio: int, end_ns: int, times: np.ndarray) -> None:
        torch = self._torch
        audio = np.concatenate(self._audio) if len(self._audio) > 1 else self._audio[0]
        i0 = a - self._audio_drop
        win = np.ascontiguousarray(audio[i0 : i0 + n_audio].T)  # (channels, n_audio) int16
        # drop audio no later window needs
        nxt = int(np.rint((self._k + 1) * self.wcfg.hop_samples(self._rate()))) - self._audio_drop
        self._audio = [audio[nxt:]]
        self._audio_drop += nxt
        mel = self._lm(win[None])  # (1, channels, 64, frames)
        norm = self.run.norm
        wr = self._series(self._wrench, times)
        ve = self._series(self._vel, times)
        batch = {
            "mel": torch.from_numpy(norm.standardize("mel", mel)),
            "wrench": torch.from_numpy(norm.standardize("wrench", wr[None])),
            "velocity": torch.from_numpy(norm.standardize("velocity", ve[None])),
        }
        centre = end_ns - (n_audio * _NS // (2 * self._rate()))
        ep = -1
        for b, e, name in self._intervals:
            if b <= centre and (e is None or centre < e):
                ep = _EP_INDEX.get(name, -1)
        with torch.no_grad():
            toks = [self.model.fuse(self.model.encode_windows(batch, m)) for m in self.model.config.modalities]
            h_new = torch.stack(toks, dim=1)  # (1, n_mod, d_hidden)
            self._h = h_new if self._h is None else torch.cat([self._h, h_new], dim=1)
            self._ep += [ep] * h_new.shape[1]
            topk = self.model.topk
            if topk is not None and self._h.shape[1] > topk.k:
                scores = topk.scores(self._h)[0]
                keep = torch.topk(scores, topk.k).indices.sort().values
                self._h = self._h[:, keep]
                self._ep = [self._ep[i] for i in keep.tolist()]
        self.n_windows += 1
        t_s = (end_ns - (self._t0_ns or 0)) / _NS
        if t_s + 1e-9 >= self._next_print_s:
            est = self._decode(t_s)
            self.estimates.append(est)
            self.emit(est.line())
            while self._next_print_s <= t_s + 1e-9:
                self._next_print_s += self.every_s

    def _decode(self, t_s: float | None = None) -> Estimate:
        torch = self._torch
        h = self._h
        k = self.model.topk.k if self.model.topk is not None else 1
        n = h.shape[1]
        valid = torch.ones(1, max(n, k), dtype=torch.bool)
        if n < k:  # fewer tokens than K so far: pad, masked out
            h = torch.cat([h, h.new_zeros(1, k - n, h.shape[-1])], dim=1)
            valid[:, n:] = False
        ep = torch.tensor([self._ep + [-1] * (h.shape[1] - n)], dtype=torch.long)
        with torch.no_grad():
            feat, *_ = self.model._pool(h, valid, ep, torch.Generator().manual_seed(0))
            emb, logits = self.model._finish(feat)
        pred, margin = {}, {}
        for a in AXES:
            score = logits[a][0] if logits is not None else emb[0] @ self.run.anchors[a].T
            top = torch.topk(score, 2)
            pred[a] = AXIS_CLASSES[a][int(top.indices[0])]
            margin[a] = float(top.values[0] - top.values[1])
        if t_s is None:
            t_s = (self._audio_n / self._rate()) if self._t0_ns is not None else 0.0
        return Estimate(round(float(t_s), 3), self.n_windows, pred, margin)


def _stderr(line: str) -> None:
    sys.stderr.write(line + "\n")
    sys.stderr.flush()
