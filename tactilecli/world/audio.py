"""Vibrotactile audio of the synthetic world: modal synthesis plus label-free noise.

What a fingertip contact microphone hears, channel by channel (44.1 kHz):

- every impulse on the container (taps, rattles, grain collisions, crackle of a buckling wall)
  rings the container's modes (:func:`tactilecli.world.physics.content_modes`); the spectrum of
  the excitation rolls off above ~1/t_c (half-sine contact of duration t_c), so a soft contact
  excites a narrower band;
- impulses on a surface ring the surface's modes (table, ceramic) and the air cavity above the
  contents (:func:`tactilecli.world.physics.cavity_frequency`);
- dense excitations (friction while sliding, grain hiss, slosh) are noise with an envelope
  from the physics, coloured by the wall substance and also fed through the modes;
- robot motor noise rising with the arm's speed (heard by both fingertips alike), room and
  electronic noise (independent per channel), a gain that varies per trial, int16 clipping.

Modes are one-pole complex resonators (impulse response e^{-t/tau} cos(2 pi f t)) run only over
the "active" stretches (impulses plus their decay tails), so a 223 s trial costs little more
than its noise.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import lfilter

from tactilecli.world.objects import ObjectSpec
from tactilecli.world.physics import SURFACES, cavity_frequency, content_modes

__all__ = ["AudioEngine", "Excitation", "render_contact_audio"]

SAMPLE_RATE = 44100
#: Microphone sensitivity: full scale (1.0) per m/s of wall velocity, and per N of contact force.
VELOCITY_SCALE = 0.6
FORCE_SCALE = 0.0015
ROOM_LEVEL = 0.0025
MOTOR_LEVEL = 0.006
NOISE_TABLE = 1 << 17
_BLOCK = 4096
_FADE = 128
_FADE_IN = (0.5 - 0.5 * np.cos(np.pi * (np.arange(_FADE) + 0.5) / _FADE)).astype(np.float32)
_FADE_OUT = np.sqrt(1.0 - _FADE_IN).astype(np.float32)
_FADE_IN = np.sqrt(_FADE_IN).astype(np.float32)
MAX_TAIL_S = 2.5
#: Motor tones (docs/world.md, "Motor noise"): joint speed (rad/s) -> motor rotation rate through
#: a harmonic drive of ratio GEAR_RATIO; tonal lines at these multiples of the rotation rate, with
#: these gains relative to the motor-noise level; a rumble (noise below RUMBLE_HZ) beside them.
GEAR_RATIO = 100.0
MOTOR_LINES = (2.0, 4.0, 8.0)
MOTOR_LINE_GAINS = (0.8, 0.5, 0.3)
RUMBLE_HZ = 150.0
_TONE_DEC = 8
_TONE_W = (np.arange(_TONE_DEC) / _TONE_DEC).astype(np.float32)
RUMBLE_GAIN = 0.6


_KERNELS: Any = None
_NO_KERNELS = False


def _kernels() -> Any:
    """The compiled kernels (``tactilecli.world._kernels``), or None: numba missing, or
    ``TACTILECLI_NO_NUMBA=1`` (read at each call). Both paths give the same samples."""
    global _KERNELS, _NO_KERNELS
    if os.environ.get("TACTILECLI_NO_NUMBA", "").strip().lower() not in ("", "0", "false", "no"):
        return None
    if _KERNELS is None and not _NO_KERNELS:
        try:
            from tactilecli.world import _kernels as k

            _KERNELS = k
        except ImportError:
            _NO_KERNELS = True
    return _KERNELS


@dataclass
class Excitation:
    """Impulses for the audio engine, times in audio samples from the chunk start.

    target: 0 container modes, 1 table modes, 2 ceramic modes (plus the cavity).
    """

    sample: np.ndarray  # int64 [k]
    impulse: np.ndarray  # float64 [k]  N s
    contact_s: np.ndarray  # float64 [k]  half-sine contact duration
    target: np.ndarray  # int8 [k]

    @staticmethod
    def empty() -> Excitation:
        return Excitation(np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0, np.int8))

    @staticmethod
    def concat(parts: list[Excitation]) -> Excitation:
        parts = [p for p in parts if p.sample.size]
        if not parts:
            return Excitation.empty()
        return Excitation(np.concatenate([p.sample for p in parts]), np.concatenate([p.impulse for p in parts]),
                          np.concatenate([p.contact_s for p in parts]),
                          np.concatenate([p.target for p in parts]).astype(np.int8))


def _half_sine_spectrum(f: np.ndarray, tc: np.ndarray) -> np.ndarray:
    """|F(f)| / |F(0)| of a half-sine pulse of duration tc: |cos(pi f tc)| / |1 - (2 f tc)^2|."""
    x = 2.0 * f * tc
    den = 1.0 - x**2
    safe = np.where(np.abs(den) < 1e-6, 1e-6, den)
    s = np.abs(np.cos(np.pi * f * tc) / safe)
    return np.where(np.abs(den) < 1e-6, np.pi / 4, s)


class AudioEngine:
    """Per-trial audio synthesis for one object: modes, per-mic coupling, noise tables, gain.

    Args:
        obj: the object (its modes as filled, via ``content_modes``).
        n_mics: fingertip microphones; mic_phase_rad: angle of the fingertip line on the wall.
        table_xy: (x, y) where the object stands (m) - sets the table-mode gains (mode shapes).
        seed: everything random in this trial's audio.
    """

    def __init__(self, obj: ObjectSpec, *, n_mics: int = 2, sample_rate: int = SAMPLE_RATE, seed: int = 0,
                 mic_phase_rad: float = 0.0, table_xy: tuple[float, float] = (0.5, 0.0)) -> None:
        self.obj = obj
        self.fs = int(sample_rate)
        self.n_mics = int(n_mics)
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0xA0D10]))
        # grasp-to-grasp nuisances: how firmly the fingertips press (damping they add, coupling of
        # each mode to each microphone), the room's level and the motor noise's level this trial
        self.grip_loss = float(np.exp(self.rng.normal(math.log(2e-3), 0.5)))
        cm = content_modes(obj, grip_loss=self.grip_loss)
        self.room_level = ROOM_LEVEL * float(np.exp(self.rng.normal(0.0, 0.5)))
        self.motor_level = MOTOR_LEVEL * float(np.exp(self.rng.normal(0.0, 0.3)))
        freqs = [cm.freq_hz]
        decays = [cm.decay_s]
        # container modes couple to each fingertip by the mode shape cos(n (phi_mic + phi0))
        phases = mic_phase_rad + np.pi * np.arange(self.n_mics)[:, None] / max(self.n_mics, 1) * 2
        g_cont = cm.gain[None, :] * (0.35 + 0.65 * np.abs(np.cos(cm.n_circ[None, :] * phases
                                                                   + self.rng.uniform(0, np.pi, cm.gain.size))))
        # surfaces: a plate's mode shapes make the gains depend on where the object stands
        tx, ty = table_xy
        table = SURFACES["table"]["modes"]
        ceramic = SURFACES["ceramic"]["modes"]
        tgain = np.array([g * (0.3 + 0.7 * abs(math.sin((k + 1) * math.pi * (tx - 0.2) / 0.7)
                                                 * math.cos((k + 1) * math.pi * ty / 0.8)))
                          for k, (_, _, g) in enumerate(table)])
        cgain = np.array([g for _, _, g in ceramic])
        tf = np.array([f for f, _, _ in table]) * (1 + 0.01 * self.rng.standard_normal(len(table)))
        cf = np.array([f for f, _, _ in ceramic]) * (1 + 0.005 * self.rng.standard_normal(len(ceramic)))
        freqs += [tf, cf, np.array([cavity_frequency(obj)])]
        decays += [1.0 / (np.pi * tf * np.array([e for _, e, _ in table])),
                   1.0 / (np.pi * cf * np.array([e for _, e, _ in ceramic])),
                   np.array([25.0 / (np.pi * freqs[-1][0])])]  # cavity Q ~ 25
        self.freq = np.concatenate(freqs)
        self.decay = np.minimum(np.concatenate(decays), 4.0)
        m_c, m_t, m_k = cm.gain.size, len(table), len(ceramic)
        self.groups = {0: slice(0, m_c), 1: slice(m_c, m_c + m_t), 2: slice(m_c + m_t, m_c + m_t + m_k + 1)}
        gains = np.zeros((self.n_mics, self.freq.size))
        gains[:, :m_c] = g_cont * np.exp(self.rng.normal(0.0, 0.35, size=g_cont.shape))
        mic_jitter = np.exp(0.1 * self.rng.standard_normal((self.n_mics, 1)))
        gains[:, m_c:m_c + m_t] = 0.25 * tgain[None, :] * mic_jitter
        gains[:, m_c + m_t:m_c + m_t + m_k] = 0.35 * cgain[None, :] * mic_jitter
        gains[:, -1] = 0.3 * mic_jitter[:, 0]
        self.mode_gain = gains
        # modal mass: velocity per unit impulse scales with 1 / (container mass)
        self.modal_mass = max(obj.empty_mass_kg, 1e-3) * 0.5
        self.poles = np.exp((-1.0 / self.decay + 2j * np.pi * self.freq) / self.fs)
        self.state = np.zeros(self.freq.size, np.complex128)  # resonator state at the chunk end
        self.tail_left = 0  # samples of ringing still due at the start of the next chunk
        self.max_tail = int(min(4.0 * float(np.max(self.decay[: m_c + m_t + m_k + 1])), MAX_TAIL_S) * self.fs)
        # noise tables: room/electronic (per channel), motor, and a friction noise coloured by the wall
        tables = self.rng.standard_normal((self.n_mics + 4, NOISE_TABLE + _BLOCK + _FADE)).astype(np.float32)
        room = lfilter([1.0, 0.0], [1.0, -0.85], tables[: self.n_mics], axis=1) * 0.5
        self.room = room.astype(np.float32)
        self.motor = lfilter([1.0, -0.6], [1.0, -0.3], tables[self.n_mics]).astype(np.float32)
        a = math.exp(-2 * math.pi * obj.roughness_hz / self.fs)
        self.friction = (lfilter([1 - a], [1.0, -a], tables[self.n_mics + 1]) * 3.0).astype(np.float32)
        # band noise for grains and slosh (300 Hz - 3 kHz)
        hp = lfilter([1.0, -1.0], [1.0, -0.96], tables[self.n_mics + 2])
        a2 = math.exp(-2 * math.pi * 3000 / self.fs)
        self.band = (lfilter([1 - a2], [1.0, -a2], hp) * 2.0).astype(np.float32)
        a3 = math.exp(-2 * math.pi * RUMBLE_HZ / self.fs)  # gear and bearing rumble
        self.rumble = (lfilter([1 - a3], [1.0, -a3], lfilter([1 - a3], [1.0, -a3], tables[self.n_mics + 3]))
                       * (self.fs / (2 * math.pi * RUMBLE_HZ)) ** 0.5).astype(np.float32)
        self.motor_phase = self.rng.uniform(0, 2 * np.pi, len(MOTOR_LINES))
        self.line_gain = np.array(MOTOR_LINE_GAINS) * np.exp(self.rng.normal(0.0, 0.3, len(MOTOR_LINES)))
        self.gain = float(np.exp(self.rng.normal(0.0, 0.3)))  # per-trial gain (preamp, coupling)

    # ------------------------------------------------------------------------------------------
    def _gather(self, table: np.ndarray, n: int) -> np.ndarray:
        """n samples of a noise table, read in blocks from random offsets, cross-faded over
        ``_FADE`` samples so the joins do not click."""
        out = np.empty(n + _FADE, np.float32)
        offs = self.rng.integers(0, NOISE_TABLE - _FADE, size=(n + _BLOCK - 1) // _BLOCK)
        out[:_FADE] = 0.0
        kern = _kernels()
        if kern is not None:
            kern.gather(out, table, offs, _BLOCK, _FADE, _FADE_OUT, _FADE_IN)
            return out[:n]
        for i, o in enumerate(offs):
            a = i * _BLOCK
            seg = out[a:a + _BLOCK + _FADE]
            src = table[o:o + seg.size]
            seg[:_FADE] = seg[:_FADE] * _FADE_OUT + src[:_FADE] * _FADE_IN
            seg[_FADE:] = src[_FADE:]
        return out[:n]

    def render(self, n: int, exc: Excitation, *, motor_env: np.ndarray | None = None,
               noise_env: dict[str, np.ndarray] | None = None, joint_speed: np.ndarray | None = None) -> np.ndarray:
        """Render one chunk of ``n`` samples: float32 [shape=(n, n_mics)], full scale 1.0.

        motor_env: [n] motor-noise amplitude; noise_env: {"friction"|"band": [n] amplitude};
        joint_speed: [n] representative joint speed (rad/s) for the motor's tonal lines; all at
        the audio rate (zeros where silent).
        """
        out = np.zeros((self.n_mics, n), np.float32)
        self._modal(out, n, exc, noise_env or {})
        for c in range(self.n_mics):
            out[c] += self.room_level * self._gather(self.room[c], n)
        if motor_env is not None:
            motor = self._gather(self.motor, n)
            moving = joint_speed is not None and bool(np.any(joint_speed > 1e-3))
            if moving:
                assert joint_speed is not None
                js = joint_speed.astype(np.float64)
                motor += np.float32(RUMBLE_GAIN) * self._gather(self.rumble, n) * np.minimum(
                    js, 3.0).astype(np.float32)
                # the lines lie below 1 kHz: their phase is computed every _TONE_DEC samples and
                # the summed tone interpolated linearly to the audio rate
                js_d = js[::_TONE_DEC]
                cyc = np.cumsum(js_d * (GEAR_RATIO / (2 * np.pi) * _TONE_DEC / self.fs))  # motor turns
                tone = np.zeros(js_d.size + 1)
                for k, (h, g) in enumerate(zip(MOTOR_LINES, self.line_gain)):
                    ph = self.motor_phase[k] + 2 * np.pi * h * np.concatenate([[0.0], cyc])
                    tone += g * np.sin(ph)
                    self.motor_phase[k] = float(np.interp(n, np.arange(ph.size) * _TONE_DEC, ph) % (2 * np.pi))
                t32 = tone.astype(np.float32)
                lerp = t32[:-1, None] + (t32[1:] - t32[:-1])[:, None] * _TONE_W[None, :]
                motor += lerp.reshape(-1)[:n]
            motor *= motor_env.astype(np.float32) * np.float32(self.motor_level)
            for c in range(self.n_mics):
                out[c] += motor * (1.0 - 0.15 * c)
        for name, env in (noise_env or {}).items():
            nz = np.flatnonzero(env > 1e-7)
            if nz.size:
                lo, hi = int(nz[0]), int(nz[-1]) + 1
                table = self.friction if name == "friction" else self.band
                noise = self._gather(table, hi - lo) * env[lo:hi].astype(np.float32)
                for c in range(self.n_mics):
                    out[c, lo:hi] += noise * (0.8 + 0.2 * c)
        out *= np.float32(self.gain)
        return out.T

    def _modal(self, out: np.ndarray, n: int, exc: Excitation, noise_env: dict[str, np.ndarray]) -> None:
        m = self.freq.size
        active = np.zeros(n + 1, np.int32)
        if self.tail_left > 0:
            active[0] += 1
            active[min(self.tail_left, n)] -= 1
        keep = (exc.sample >= 0) & (exc.sample < n)
        smp, imp, tc, tgt = exc.sample[keep], exc.impulse[keep], exc.contact_s[keep], exc.target[keep]
        if smp.size:
            np.add.at(active, smp, 1)
            np.add.at(active, np.minimum(smp + self.max_tail, n), -1)
        dense = {k: v for k, v in noise_env.items() if np.any(v > 1e-7)}
        for env in dense.values():
            nz = np.flatnonzero(env > 1e-7)
            active[nz[0]] += 1
            active[min(int(nz[-1]) + self.max_tail, n)] -= 1
        mask = np.cumsum(active[:n]) > 0
        if not mask.any():
            self.state[:] = 0
            self.tail_left = max(self.tail_left - n, 0)
            return
        idx = np.flatnonzero(mask)
        # excitation per mode on the active samples
        x = np.zeros((m, idx.size), np.float32)
        pos = np.searchsorted(idx, smp)
        if smp.size:
            amp = np.zeros((m, smp.size))
            spectrum = imp[None, :] * _half_sine_spectrum(self.freq[:, None], tc[None, :])
            g0, g1, g2 = self.groups[0], self.groups[1], self.groups[2]
            amp[g0] = spectrum[g0]  # the container rings for every impulse (its bottom is struck)
            on_table, on_ceramic = tgt == 1, tgt == 2
            amp[g1] = spectrum[g1] * on_table[None, :]
            amp[g2] = spectrum[g2] * on_ceramic[None, :]
            # the air cavity is driven by every surface impact, harder by the stiffer ceramic
            amp[m - 1] = spectrum[m - 1] * (on_table + 2.0 * on_ceramic)
            kern = _kernels()
            if kern is not None:
                kern.scatter_add(x, pos.astype(np.int64), amp / self.modal_mass)
            else:
                np.add.at(x.T, pos, (amp / self.modal_mass).T)
        for name, env in dense.items():
            e = env[idx]
            if name == "friction":
                drive = self._gather(self.friction, idx.size) * e * 0.002 / self.modal_mass
                x[self.groups[0]] += drive[None, :] * 0.5
                x[self.groups[1]] += drive[None, :]
            else:
                drive = self._gather(self.band, idx.size) * e * 0.001 / self.modal_mass
                x[self.groups[0]] += drive[None, :]
        # run each resonator over each contiguous active run (state carried across chunks)
        breaks = np.flatnonzero(np.diff(idx) > 1) + 1
        starts = np.concatenate([[0], breaks])
        ends = np.concatenate([breaks, [idx.size]])
        y = np.zeros((m, idx.size), np.float32)
        ring = (6.0 * self.decay * self.fs).astype(np.int64) + 1  # samples until a mode is 60 dB down
        last_run = idx[-1] == n - 1
        new_state = np.zeros_like(self.state)
        kern = _kernels()
        if kern is not None:
            carry = bool(idx[0] == 0 and self.tail_left > 0)
            zi = np.zeros_like(self.state)
            if carry:
                for k in np.flatnonzero(self.state != 0).tolist():
                    zi[k] = self.poles[k] * self.state[k]
            kern.resonate(x, y, self.poles, zi, self.state != 0, carry, ring, starts.astype(np.int64),
                          ends.astype(np.int64), bool(idx[-1] == n - 1), new_state)
        for s, e in zip(starts, ends) if kern is None else ():
            carry = idx[s] == 0 and self.tail_left > 0
            seg = x[:, s:e] != 0
            has = seg.any(axis=1)
            last = (e - s - 1) - np.argmax(seg[:, ::-1], axis=1)  # last excited sample per mode
            for k in range(m):
                if not has[k] and not (carry and self.state[k] != 0):
                    continue
                stop = min(e, s + int(ring[k]) + (int(last[k]) if has[k] else 0))
                zi = np.array([self.poles[k] * self.state[k]]) if carry else np.zeros(1, np.complex128)
                yk, _ = lfilter([1.0], [1.0, -self.poles[k]], x[k, s:stop], zi=zi)
                y[k, s:stop] = yk.real
                if e == idx.size and last_run and stop == e:
                    new_state[k] = yk[-1]
        self.state = new_state
        if idx[-1] == n - 1:
            last_start = int(idx[starts[-1]])
            # ringing continues into the next chunk until the tail of the last excitation ends
            last_exc = max([int(smp.max()) if smp.size else -1] +
                           [int(np.flatnonzero(v > 1e-7)[-1]) for v in dense.values()] + [last_start - 1])
            self.tail_left = max(last_exc + self.max_tail - n, 0) if last_exc >= 0 else max(self.tail_left - n, 0)
        else:
            self.tail_left = 0
        mixed = (self.mode_gain.astype(np.float32) * np.float32(VELOCITY_SCALE)) @ y
        for s, e in zip(starts, ends):
            out[:, idx[s]:idx[s] + (e - s)] += mixed[:, s:e]
        # the contact force pulse itself (a thump of length t_c), heard through the structure
        for s0, j, t in zip(smp, imp, tc):
            length = max(int(t * self.fs), 1)
            pulse = np.sin(np.pi * (np.arange(length) + 0.5) / length) * (np.pi * j / (2 * t)) * FORCE_SCALE
            end = min(int(s0) + length, n)
            out[:, int(s0):end] += pulse[: end - int(s0)].astype(np.float32)[None, :]


def to_int16(audio: np.ndarray) -> np.ndarray:
    """Full scale 1.0 -> int16 with clipping at full scale. [shape=(n, ch)]."""
    x = np.multiply(audio, np.float32(32767.0), dtype=np.float32)
    np.clip(x, -32768.0, 32767.0, out=x)
    np.rint(x, out=x)
    return x.astype(np.int16)


def render_contact_audio(obj: ObjectSpec, impulses: np.ndarray, duration_s: float, *,
                         sample_rate: int = SAMPLE_RATE, n_mics: int = 2, seed: int = 0,
                         speed_m_s: np.ndarray | None = None) -> np.ndarray:
    """Contact sound of ``obj`` for impulses from any simulator (e.g. MuJoCo contacts).

    Args:
        obj: the held object.
        impulses: float [shape=(k, 2..4)] rows ``(time_s, impulse_ns[, contact_s[, target]])``:
            time from the clip start (s), contact impulse (N s), contact duration (s, default
            from Hertz: :func:`tactilecli.world.physics.impact` is the usual source; 1 ms if
            absent), target 0 = the container itself, 1 = the table, 2 = the ceramic surface.
        duration_s: clip length (s).
        speed_m_s: optional arm speed at the audio rate or at any rate [shape=(m,)] (m/s) for the
            motor noise (resampled to the clip).
    Returns:
        int16 [shape=(round(duration_s * sample_rate), n_mics)], same scale as the sensor model.
    """
    n = int(round(duration_s * sample_rate))
    imp = np.asarray(impulses, dtype=np.float64).reshape(-1, np.asarray(impulses).shape[-1] if np.size(impulses) else 2)
    eng = AudioEngine(obj, n_mics=n_mics, sample_rate=sample_rate, seed=seed)
    k = imp.shape[0]
    exc = Excitation(
        np.rint(imp[:, 0] * sample_rate).astype(np.int64) if k else np.zeros(0, np.int64),
        imp[:, 1] if k else np.zeros(0),
        imp[:, 2] if imp.shape[1] > 2 else np.full(k, 1e-3),
        (imp[:, 3] if imp.shape[1] > 3 else np.zeros(k)).astype(np.int8),
    )
    motor = None
    if speed_m_s is not None and np.size(speed_m_s):
        sp = np.asarray(speed_m_s, np.float64)
        motor = np.interp(np.linspace(0, 1, n), np.linspace(0, 1, sp.size), sp)
        joint = (np.abs(motor) / 0.5).astype(np.float32)  # TCP speed over a ~0.5 m lever
        motor = (0.05 + np.abs(motor) / 0.1).astype(np.float32)
        return to_int16(eng.render(n, exc, motor_env=motor, joint_speed=joint))
    return to_int16(eng.render(n, exc, motor_env=motor))
