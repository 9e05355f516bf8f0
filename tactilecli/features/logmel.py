"""Batched log-mel front end, equal per window to ``librosa.feature.melspectrogram`` + ``power_to_db``.

The paper (Appendix A) converts each 0.5 s vibrotactile window to "the frequency domain using STFT
(320 hop size, 64 mel bins)" and encodes it with a CNN adapted from PANN. The remaining choices
follow PANN (Kong et al. 2020, ``torchlibrosa.LogmelFilterBank``): n_fft 1024, periodic Hann
window, centre padding with zeros, Slaney mel scale with Slaney area normalisation, 50-14 000 Hz,
power 2, ``10 log10(max(S, 1e-10))`` with ref 1.0 and no ``top_db`` clipping (floor -100 dB).

Every window is transformed on its own, zero-padded at its own edges, exactly as librosa does
when it is called per window: with hop 0.25 s = 11 025 samples, which is not a multiple of 320,
the frames of one window never coincide with another window's, so slicing one whole-stream
spectrogram would not give the per-window result.

Speed: windows are processed in small row blocks (a few windows' frames fit in L2 cache) through
preallocated buffers (no page faults per block); the frames are windowed into a contiguous
buffer, transformed with one batched real FFT, and only the FFT bins that a mel filter touches
(bins 2-325 of 513 for the defaults) enter the power and the filterbank product. With numba
(float32, power 2: the defaults) two compiled passes do everything but the FFT and the
logarithm: one cuts, pads, scales and windows the frames, the other squares the bins and sums
each mel band over its own bins, writing (n_mels, n_frames) directly (``_logmel_kernels``);
``TACTILECLI_NO_NUMBA=1`` selects the torch-only path.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
import torch

from tactilecli.errors import ConfigError

__all__ = ["LogMel", "LogMelConfig", "logmel", "mel_filterbank"]

#: int16 full scale: samples are divided by this to lie in [-1, 1).
INT16_SCALE = 32768.0


@dataclass(frozen=True)
class LogMelConfig:
    """Log-mel settings; the defaults are the toolkit's (PANN's, with the paper's hop and bands)."""

    # signal
    sample_rate: int = 44100
    # STFT
    n_fft: int = 1024
    hop_length: int = 320
    window: str = "hann"
    center: bool = True
    pad_mode: Literal["constant", "reflect"] = "constant"
    power: float = 2.0
    # mel filterbank
    n_mels: int = 64
    fmin: float = 50.0
    fmax: float = 14000.0
    htk: bool = False
    mel_norm: str | None = "slaney"
    # decibels
    ref: float = 1.0
    amin: float = 1e-10
    top_db: float | None = None
    # arithmetic: float32 (fast; within ~3e-4 dB of librosa on sensor audio) or float64 (exact to 1e-9 dB)
    precision: Literal["float32", "float64"] = "float32"

    def __post_init__(self) -> None:
        if self.sample_rate <= 0:
            raise ConfigError(f"log-mel sample_rate {self.sample_rate} (expected > 0)")
        if self.n_fft < 16 or self.n_fft & (self.n_fft - 1):
            raise ConfigError(f"log-mel n_fft {self.n_fft} (expected a power of two >= 16)")
        if not 0 < self.hop_length <= self.n_fft:
            raise ConfigError(f"log-mel hop_length {self.hop_length} (expected 1..n_fft={self.n_fft})")
        if self.n_mels <= 0:
            raise ConfigError(f"log-mel n_mels {self.n_mels} (expected > 0)")
        if not 0 <= self.fmin < self.fmax <= self.sample_rate / 2:
            raise ConfigError(
                f"log-mel fmin {self.fmin} / fmax {self.fmax} (expected 0 <= fmin < fmax <= "
                f"sample_rate/2 = {self.sample_rate / 2})"
            )
        if self.pad_mode not in ("constant", "reflect"):
            raise ConfigError(f"log-mel pad_mode {self.pad_mode!r} (expected 'constant' or 'reflect')")
        if self.precision not in ("float32", "float64"):
            raise ConfigError(f"log-mel precision {self.precision!r} (expected 'float32' or 'float64')")
        if self.power <= 0:
            raise ConfigError(f"log-mel power {self.power} (expected > 0)")
        if self.amin <= 0 or self.ref <= 0:
            raise ConfigError(f"log-mel amin {self.amin} / ref {self.ref} (expected both > 0)")
        if self.top_db is not None and self.top_db < 0:
            raise ConfigError(f"log-mel top_db {self.top_db} (expected >= 0 or None)")

    def n_frames(self, n_samples: int) -> int:
        """Frames per window of ``n_samples`` (69 for 22 050 samples with the defaults)."""
        if self.center:
            return 1 + n_samples // self.hop_length
        if n_samples < self.n_fft:
            raise ConfigError(f"window of {n_samples} samples is shorter than n_fft {self.n_fft} (center=False)")
        return 1 + (n_samples - self.n_fft) // self.hop_length

    def librosa_kwargs(self) -> dict[str, Any]:
        """Keyword arguments that make ``librosa.feature.melspectrogram`` compute the same thing."""
        return {
            "sr": self.sample_rate, "n_fft": self.n_fft, "hop_length": self.hop_length,
            "window": self.window, "center": self.center, "pad_mode": self.pad_mode, "power": self.power,
            "n_mels": self.n_mels, "fmin": self.fmin, "fmax": self.fmax, "htk": self.htk, "norm": self.mel_norm,
        }

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["mel_scale"] = "htk" if self.htk else "slaney"
        return d


def _hz_to_mel(f: np.ndarray, htk: bool) -> np.ndarray:
    f = np.asanyarray(f, dtype=np.float64)
    if htk:
        return 2595.0 * np.log10(1.0 + f / 700.0)
    f_sp = 200.0 / 3
    mels = f / f_sp
    min_log_hz, min_log_mel, logstep = 1000.0, 1000.0 / f_sp, np.log(6.4) / 27.0
    return np.where(f >= min_log_hz, min_log_mel + np.log(np.maximum(f, 1e-300) / min_log_hz) / logstep, mels)


def _mel_to_hz(m: np.ndarray, htk: bool) -> np.ndarray:
    m = np.asanyarray(m, dtype=np.float64)
    if htk:
        return 700.0 * (10.0 ** (m / 2595.0) - 1.0)
    f_sp = 200.0 / 3
    freqs = f_sp * m
    min_log_hz, min_log_mel, logstep = 1000.0, 1000.0 / f_sp, np.log(6.4) / 27.0
    return np.where(m >= min_log_mel, min_log_hz * np.exp(logstep * (m - min_log_mel)), freqs)


def mel_filterbank(cfg: LogMelConfig) -> np.ndarray:
    """float32 [shape=(n_mels, n_fft // 2 + 1)], the same numbers as ``librosa.filters.mel``.

    Written out (librosa 0.10/0.11's algorithm, same operation order and float32 storage) so
    that ingest workers need not import librosa and scipy.signal; checked against librosa in
    tests/features/test_logmel.py. Slaney or no normalisation; other norms go through librosa.
    """
    n_bins = 1 + cfg.n_fft // 2
    fftfreqs = np.fft.rfftfreq(n=cfg.n_fft, d=1.0 / cfg.sample_rate)
    mel_f = _mel_to_hz(np.linspace(_hz_to_mel(np.asarray(cfg.fmin), cfg.htk),
                                   _hz_to_mel(np.asarray(cfg.fmax), cfg.htk), cfg.n_mels + 2), cfg.htk)
    fdiff = np.diff(mel_f)
    ramps = np.subtract.outer(mel_f, fftfreqs)
    weights = np.zeros((cfg.n_mels, n_bins), dtype=np.float32)
    for i in range(cfg.n_mels):
        lower = -ramps[i] / fdiff[i]
        upper = ramps[i + 2] / fdiff[i + 1]
        weights[i] = np.maximum(0, np.minimum(lower, upper))
    if cfg.mel_norm == "slaney":
        enorm = 2.0 / (mel_f[2:cfg.n_mels + 2] - mel_f[:cfg.n_mels])
        weights *= enorm[:, np.newaxis]
    return weights


class LogMel:
    """Per-window log-mel spectrogram of a batch of windows.

    ``lm(windows)`` with windows float [shape=(..., n_samples)] in [-1, 1] (or int16, scaled by
    1/32768) returns float32 dB [shape=(..., n_mels, n_frames)]. ``lm.into(windows, out)`` writes
    into a preallocated array (a memmap slice, say) instead. During a call torch runs with
    ``threads`` intra-op threads (default 1; None leaves torch's setting alone).
    """

    def __init__(
        self, config: LogMelConfig | None = None, *, block_bytes: int = 1 << 21, n_groups: int = 4,
        threads: int | None = 1,
    ) -> None:
        self.config = cfg = config or LogMelConfig()
        self.dtype = torch.float32 if cfg.precision == "float32" else torch.float64
        if cfg.window == "hann" and cfg.mel_norm in ("slaney", None):
            # The common case without importing librosa/scipy.signal (seconds per worker process).
            fb = mel_filterbank(cfg)
            win = torch.hann_window(cfg.n_fft, periodic=True, dtype=torch.float64).numpy()
        else:
            import librosa

            try:
                fb = librosa.filters.mel(
                    sr=cfg.sample_rate, n_fft=cfg.n_fft, n_mels=cfg.n_mels, fmin=cfg.fmin, fmax=cfg.fmax,
                    # librosa checks mel_norm itself; its stubs type norm as Literal["slaney"] | float
                    htk=cfg.htk, norm=cfg.mel_norm, dtype=np.float32,  # type: ignore[arg-type]
                )
                win = librosa.filters.get_window(cfg.window, cfg.n_fft, fftbins=True)
            except Exception as exc:  # librosa raises ParameterError/ValueError for bad windows or norms
                raise ConfigError(f"log-mel window {cfg.window!r} / mel_norm {cfg.mel_norm!r}: {exc}") from exc
        touched = np.flatnonzero(fb.any(axis=0))
        if touched.size == 0:
            raise ConfigError(f"log-mel fmin {cfg.fmin} / fmax {cfg.fmax}: no FFT bin falls in any mel band")
        self._lo, self._hi = int(touched[0]), int(touched[-1]) + 1
        # (2 * n_bins, n_mels): each filter weight twice, matching (re, im) interleaved squares.
        fb_used = np.repeat(fb[:, self._lo:self._hi].T, 2, axis=0)
        self._fb = torch.from_numpy(np.ascontiguousarray(fb_used)).to(self.dtype)
        # Mel filters are narrow and sorted: split the bands into groups, each multiplied only by
        # the bins it touches (4 groups do a quarter of the dense product's work for the defaults).
        self._groups: list[tuple[int, int, int, int, torch.Tensor]] = []
        for bands in np.array_split(np.arange(cfg.n_mels), min(n_groups, cfg.n_mels)):
            m0, m1 = int(bands[0]), int(bands[-1]) + 1
            cols = np.flatnonzero(fb[m0:m1].any(axis=0))
            if cols.size == 0:
                b0 = b1 = 0
            else:
                b0, b1 = 2 * (int(cols[0]) - self._lo), 2 * (int(cols[-1]) + 1 - self._lo)
            self._groups.append((m0, m1, b0, b1, self._fb[b0:b1, m0:m1].contiguous()))
        self._win = torch.from_numpy(np.asarray(win)).to(self.dtype)
        # The compiled path's sparse filterbank: band m's nonzero bins b0..b1 and their weights.
        self._sparse: tuple[np.ndarray, ...] | None = None
        if cfg.precision == "float32" and cfg.power == 2.0:
            nz = [np.flatnonzero(fb[m]) for m in range(cfg.n_mels)]
            b_lo = np.array([z[0] if z.size else self._lo for z in nz], dtype=np.int64)
            b_hi = np.array([z[-1] + 1 if z.size else self._lo for z in nz], dtype=np.int64)
            w_ofs = np.concatenate([[0], np.cumsum(b_hi - b_lo)[:-1]]).astype(np.int64)
            weights = np.concatenate([fb[m, b_lo[m]:b_hi[m]] for m in range(cfg.n_mels)] + [np.zeros(1)])
            self._sparse = (b_lo, b_hi, w_ofs, weights.astype(np.float32),
                            np.asarray(win, dtype=np.float64).astype(np.float32))
        self._block_bytes = block_bytes
        # Blocks are small (L2-sized), so intra-op threads buy little and cost a lot on a busy
        # machine; torch runs with ``threads`` threads during a call (None: leave torch's setting).
        # Parallelism comes from processing files in several processes (ingest --jobs).
        self._threads = threads
        self._buffers: dict[tuple[Any, ...], dict[str, Any]] = {}  # tensors, or arrays for the compiled path

    @property
    def n_mels(self) -> int:
        return self.config.n_mels

    def n_frames(self, n_samples: int) -> int:
        return self.config.n_frames(n_samples)

    def block_rows(self, n_samples: int) -> int:
        """Rows (window-channels) per block so that one block's frames take about ``block_bytes``."""
        per_row = self.n_frames(n_samples) * self.config.n_fft * (4 if self.dtype == torch.float32 else 8)
        return max(1, self._block_bytes // per_row)

    def _buf(self, rows: int, n_samples: int) -> dict[str, torch.Tensor]:
        key = (rows, n_samples)
        buf = self._buffers.get(key)
        if buf is None:
            cfg = self.config
            pad = cfg.n_fft // 2 if cfg.center else 0
            nf = self.n_frames(n_samples)
            nb = self._hi - self._lo
            buf = {
                "padded": torch.zeros(rows, n_samples + 2 * pad, dtype=self.dtype),
                "frames": torch.empty(rows, nf, cfg.n_fft, dtype=self.dtype),
                "power": torch.empty(rows, nf, 2 * nb, dtype=self.dtype),
                "mel": torch.empty(rows, nf, cfg.n_mels, dtype=self.dtype),
            }
            for i, (m0, m1, _, _, _) in enumerate(self._groups):
                buf[f"mel{i}"] = torch.empty(rows, nf, m1 - m0, dtype=self.dtype)
            if len(self._buffers) > 4:
                self._buffers.clear()
            self._buffers[key] = buf
        return buf

    def _block(self, x: torch.Tensor, scale: float) -> torch.Tensor:
        """x: [shape=(rows, n_samples)] -> float dB [shape=(rows, n_frames, n_mels)] (a buffer view)."""
        cfg = self.config
        rows, n = x.shape
        b = self._buf(rows, n)
        pad = cfg.n_fft // 2 if cfg.center else 0
        padded = b["padded"]
        body = padded[:, pad:pad + n]
        body.copy_(x)
        if scale != 1.0:
            body.mul_(scale)
        if pad and cfg.pad_mode == "reflect":
            if n <= pad:
                raise ConfigError(f"reflect padding needs windows longer than {pad} samples (got {n})")
            padded[:, :pad].copy_(body[:, 1:pad + 1].flip(-1))
            padded[:, pad + n:].copy_(body[:, n - pad - 1:n - 1].flip(-1))
        frames = padded.unfold(-1, cfg.n_fft, cfg.hop_length)
        torch.mul(frames, self._win, out=b["frames"])
        # rfft into a fresh tensor: with ``out=`` torch computes into a temporary and copies
        # (measured: 659 vs 467 us for a 7 x 69 x 1024 block on one thread).
        spec = torch.fft.rfft(b["frames"])
        used = torch.view_as_real(spec)[:, :, self._lo:self._hi].reshape(rows, -1, 2 * (self._hi - self._lo))
        power = torch.square(used, out=b["power"])
        if cfg.power == 2.0:
            parts = []
            for i, (_m0, _m1, b0, b1, fb_g) in enumerate(self._groups):
                part = b[f"mel{i}"]
                if b1 > b0:
                    torch.matmul(power[:, :, b0:b1], fb_g, out=part)
                else:
                    part.zero_()
                parts.append(part)
            mel = torch.cat(parts, dim=-1, out=b["mel"]) if len(parts) > 1 else parts[0]
        else:
            # |X|^p: the filterbank acts on magnitudes raised to p, so form |X|^2 per bin first.
            p2 = power.view(rows, power.shape[1], -1, 2).sum(-1).pow_(cfg.power / 2.0)
            mel = torch.matmul(p2, self._fb[0::2], out=b["mel"])
        mel.clamp_(min=cfg.amin).log10_().mul_(10.0)
        if cfg.ref != 1.0:
            mel.sub_(10.0 * math.log10(max(cfg.amin, cfg.ref)))
        if cfg.top_db is not None:
            peak = mel.amax(dim=(-2, -1), keepdim=True)
            torch.maximum(mel, peak - cfg.top_db, out=mel)
        return mel

    def into(self, windows: np.ndarray | torch.Tensor, out: np.ndarray) -> np.ndarray:
        """Compute into ``out`` float32 [shape=(..., n_mels, n_frames)]; returns ``out``."""
        x = torch.as_tensor(windows) if not isinstance(windows, torch.Tensor) else windows
        scale = 1.0 / INT16_SCALE if x.dtype == torch.int16 else 1.0
        if x.dtype not in (torch.int16, torch.float32, torch.float64):
            raise ConfigError(f"log-mel input dtype {x.dtype} (expected int16, float32 or float64)")
        lead, n = tuple(x.shape[:-1]), int(x.shape[-1])
        nf = self.n_frames(n)
        expected = (*lead, self.config.n_mels, nf)
        if tuple(out.shape) != expected:
            raise ConfigError(f"log-mel output shape {tuple(out.shape)} (expected {expected})")
        if out.dtype != np.float32 or not out.flags.c_contiguous or not out.flags.writeable:
            raise ConfigError("log-mel output must be a writeable C-contiguous float32 array")
        prev_threads = torch.get_num_threads()
        if self._threads is not None and self._threads != prev_threads:
            torch.set_num_threads(self._threads)
        try:
            self._into(x.reshape(-1, n), out, n, nf, scale)
        finally:
            if torch.get_num_threads() != prev_threads:
                torch.set_num_threads(prev_threads)
        return out

    def _into(self, flat_in: torch.Tensor, out: np.ndarray, n: int, nf: int, scale: float) -> None:
        k = _kernels() if self._sparse is not None else None
        if k is not None and out.size:
            self._into_compiled(k, flat_in, out, n, nf, scale)
            return
        flat_out = torch.from_numpy(out.reshape(-1, self.config.n_mels, nf)) if out.size else None
        rows_total = flat_in.shape[0]
        step = self.block_rows(n)
        for r0 in range(0, rows_total, step):
            r1 = min(rows_total, r0 + step)
            mel = self._block(flat_in[r0:r1], scale)
            assert flat_out is not None
            flat_out[r0:r1].copy_(mel.transpose(-1, -2))

    def _into_compiled(self, k: Any, flat_in: torch.Tensor, out: np.ndarray, n: int, nf: int, scale: float) -> None:
        """The float32 power-2 transform with the compiled kernels around torch's FFT."""
        cfg = self.config
        assert self._sparse is not None
        b_lo, b_hi, w_ofs, weights, win = self._sparse
        pad = cfg.n_fft // 2 if cfg.center else 0
        reflect = bool(pad and cfg.pad_mode == "reflect")
        if reflect and n <= pad:
            raise ConfigError(f"reflect padding needs windows longer than {pad} samples (got {n})")
        x = np.ascontiguousarray(flat_in.detach().cpu().numpy())
        win_s = win * np.float32(scale)  # 1/32768 is a power of two: the same product as scaling first
        fused_db = cfg.amin >= float(np.finfo(np.float32).tiny)  # the kernel's log needs a normal amin
        flat_out = out.reshape(-1, cfg.n_mels, nf)
        rows_total = x.shape[0]
        # Smaller blocks than the torch path's: the frames and their spectrum (each ~280 KB per
        # row) stay in L2 between the three passes (measured: 0.5 MB blocks 2.2x faster than 2 MB).
        step = max(1, min(self._block_bytes, _COMPILED_BLOCK_BYTES) // (nf * cfg.n_fft * 4))
        key = ("compiled", min(step, rows_total), n)
        buf = self._buffers.get(key)
        if buf is None:
            if len(self._buffers) > 4:
                self._buffers.clear()
            buf = self._buffers[key] = {
                "frames": np.empty((min(step, rows_total), nf, cfg.n_fft), dtype=np.float32),
                "p": np.empty((self._hi - self._lo, 16), dtype=np.float32),
            }
        frames, p = buf["frames"], buf["p"]
        for r0 in range(0, rows_total, step):
            r1 = min(rows_total, r0 + step)
            fr = frames[: r1 - r0]
            k.frames(x, r0, r1, win_s, cfg.hop_length, pad, reflect, fr)
            spec = torch.fft.rfft(torch.from_numpy(fr))
            k.mel_power(torch.view_as_real(spec).numpy().reshape(r1 - r0, nf, -1), self._lo, b_lo, b_hi, w_ofs,
                        weights, p, flat_out, r0, cfg.amin, fused_db)
            mel = torch.from_numpy(flat_out[r0:r1])
            if not fused_db:
                mel.clamp_(min=cfg.amin).log10_().mul_(10.0)
            if cfg.ref != 1.0:
                mel.sub_(10.0 * math.log10(max(cfg.amin, cfg.ref)))
            if cfg.top_db is not None:
                peak = mel.amax(dim=(-2, -1), keepdim=True)
                torch.maximum(mel, peak - cfg.top_db, out=mel)

    def __call__(self, windows: np.ndarray | torch.Tensor) -> np.ndarray:
        shape = tuple(windows.shape)
        out = np.empty((*shape[:-1], self.config.n_mels, self.n_frames(int(shape[-1]))), dtype=np.float32)
        return self.into(windows, out)


_KERNELS: Any = None
_COMPILED_BLOCK_BYTES = 1 << 19


def _kernels() -> Any:
    """The compiled log-mel kernels, or None (numba missing, or ``TACTILECLI_NO_NUMBA=1``)."""
    global _KERNELS
    if os.environ.get("TACTILECLI_NO_NUMBA", "").strip().lower() not in ("", "0", "false", "no"):
        return None
    if _KERNELS is None:
        try:
            from tactilecli.features import _logmel_kernels

            _KERNELS = _logmel_kernels
        except ImportError:
            _KERNELS = False
    return _KERNELS or None


_CACHE: dict[tuple[LogMelConfig, int], LogMel] = {}


def logmel(windows: np.ndarray | torch.Tensor, config: LogMelConfig | None = None) -> np.ndarray:
    """float32 dB [shape=(..., n_mels, n_frames)] of windows [shape=(..., n_samples)].

    Reuses one :class:`LogMel` (filterbank and buffers) per configuration and thread, so calling
    it every control step costs only the transform.
    """
    import threading

    key = (config or LogMelConfig(), threading.get_ident())
    lm = _CACHE.get(key)
    if lm is None:
        if len(_CACHE) > 16:
            _CACHE.clear()
        lm = _CACHE[key] = LogMel(key[0])
    return lm(windows)
