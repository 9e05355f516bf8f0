"""Fingertip microphones during manipulation: the world's contact-sound model driven by MuJoCo.

Each 15 Hz step the scene's contact excitations (:class:`~tactilecli.scenes.sim.ContactEvent`:
rises of the normal force at the pads and between the object and the furniture, sliding at the
pads) become an :class:`tactilecli.world.audio.Excitation` for the object the fingers touch, and
the world's :class:`~tactilecli.world.audio.AudioEngine` of that object renders the step's
2940 samples (44.1 kHz) with its modes, the table's modes, friction noise and motor noise from
the arm's speed. Contacts of objects the fingers do not touch are not heard (a contact
microphone on a fingertip hears mostly what it touches).

``mel_window()`` gives the log-mel of the last 1 s (139 frames: 44 160 samples at hop 320, the
toolkit's log-mel front end), the policy's online vibrotactile input.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tactilecli.scenes._spec import SceneObjectSpec
from tactilecli.scenes.sim import CONTROL_HZ, ContactEvent

__all__ = ["MEL_FRAMES", "SAMPLE_RATE", "WINDOW_SAMPLES", "SceneMicrophones"]

SAMPLE_RATE = 44100
STEP_SAMPLES = SAMPLE_RATE // CONTROL_HZ  # 2940
#: Samples of the online window: 138 hops of 320 (1.0014 s) -> 139 centred frames.
WINDOW_SAMPLES = 138 * 320
MEL_FRAMES = 139
FRICTION_GAIN = 0.02  # noise amplitude per N m/s of sliding power at the pads


class SceneMicrophones:
    """Streaming contact microphones for one scene (deterministic given ``seed``)."""

    def __init__(self, specs: Sequence[SceneObjectSpec], xyz: Sequence[np.ndarray], *, n_mics: int = 2,
                 seed: int = 0) -> None:
        from tactilecli.world.audio import AudioEngine

        self.n_mics = n_mics
        self._engines = []
        for k, (spec, p) in enumerate(zip(specs, xyz)):
            obj = spec.source if spec.source is not None else None
            if obj is None:
                from tactilecli.errors import ConfigError

                raise ConfigError(f"object {spec.object_id}: no world ObjectSpec to synthesise its sound from")
            self._engines.append(AudioEngine(obj, n_mics=n_mics, seed=seed * 131 + k,
                                             table_xy=(float(p[0]), float(p[1]))))
        self._active = 0
        self._ring = np.zeros((WINDOW_SAMPLES, n_mics), np.int16)
        self._mel = None
        self.samples_written = 0

    def step(self, events: list[ContactEvent], t0_s: float, arm_speed_m_s: float, held: int) -> np.ndarray:
        """Render one control step: int16 [shape=(2940, n_mics)]."""
        from tactilecli.world.audio import Excitation, to_int16

        touched = [e.obj for e in events if e.finger == 0]
        if held >= 0:
            self._active = held
        elif touched:
            self._active = max(set(touched), key=touched.count)
        obj = self._active
        mine = [e for e in events if e.obj == obj and e.target >= 0 and (e.finger == 0 or held == obj)]
        n = STEP_SAMPLES
        if mine:
            idx = np.clip(np.rint((np.array([e.t_s for e in mine]) - t0_s) * SAMPLE_RATE).astype(np.int64), 0, n - 1)
            exc = Excitation(idx, np.array([e.impulse_ns for e in mine]), np.full(len(mine), 1e-3),
                             np.array([e.target for e in mine], dtype=np.int8))
        else:
            exc = Excitation.empty()
        friction = np.zeros(n, np.float32)
        for e in events:
            if e.obj == obj and e.target == -1:
                k = int(np.clip(round((e.t_s - t0_s) * SAMPLE_RATE), 0, n - 1))
                friction[max(0, k - 45):k + 45] += FRICTION_GAIN * e.slip
        motor = np.full(n, 0.05 + arm_speed_m_s / 0.1, np.float32)
        noise = {"friction": friction} if friction.any() else {}
        audio = to_int16(self._engines[obj].render(n, exc, motor_env=motor, noise_env=noise))
        self._ring = np.concatenate([self._ring[n:], audio], axis=0)
        self.samples_written += n
        return audio

    def window(self) -> np.ndarray:
        """The last 1 s: int16 [shape=(44160, n_mics)] (zeros before the episode started)."""
        return self._ring.copy()


def mel_of_window(window: np.ndarray) -> np.ndarray:
    """float32 [shape=(n_mics, 64, 139)] log-mel dB of an int16 window [shape=(44160, n_mics)]."""
    from tactilecli.features.logmel import logmel

    x = np.asarray(window, dtype=np.float32).T / 32768.0
    return logmel(x).astype(np.float32)
