"""Physics tests: each would fail if the world's physics were wrong."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tactilecli.world import physics
from tactilecli.world.audio import render_contact_audio
from tactilecli.world.objects import make_object
from tactilecli.world.sensors import MOTION_RATE, Motion, simulate_sensors


def held_motion(obj, seconds: float, *, lateral_step_m: float = 0.0, tilt_deg: float = 0.0) -> Motion:
    """Stand on the table, get lifted 10 cm in 1 s, then (optionally) jerk sideways and hold."""
    n = int(seconds * MOTION_RATE)
    t = np.arange(n) / MOTION_RATE
    p = np.zeros((n, 3))
    p[:, 2] = obj.height_m - 0.025 + 0.1 * np.clip(t / 1.0, 0, 1)
    if lateral_step_m:
        s = np.clip((t - 1.5) / 0.15, 0, 1)
        p[:, 0] = lateral_step_m * (10 * s**3 - 15 * s**4 + 6 * s**5)
    R = np.repeat(np.diag([1.0, -1.0, -1.0])[None], n, axis=0)
    if tilt_deg:
        th = math.radians(tilt_deg) * np.clip((t - 1.5) / 0.05, 0, 1)
        c, s_ = np.cos(th), np.sin(th)
        Rx = np.zeros((n, 3, 3))
        Rx[:, 0, 0] = 1
        Rx[:, 1, 1], Rx[:, 2, 2], Rx[:, 1, 2], Rx[:, 2, 1] = c, c, -s_, s_
        R = np.einsum("nij,njk->nik", R, Rx)
    width = np.full(n, 2 * obj.radius_m - 1.5e-3)
    return Motion(0, p, R, width)


def dominant_hz(x: np.ndarray, rate: float, lo: float, hi: float) -> float:
    x = (x - x.mean()) * np.hanning(x.size)
    spec = np.abs(np.fft.rfft(x, 8 * x.size))
    f = np.fft.rfftfreq(8 * x.size, 1 / rate)
    band = (f > lo) & (f < hi)
    return float(f[band][np.argmax(spec[band])])


@pytest.mark.parametrize("radius, fill", [(0.035, "half"), (0.025, "half"), (0.035, "full")])
def test_sloshing_frequency_follows_radius_and_depth(radius: float, fill: str) -> None:
    obj = make_object("slosh", "plastic", "rigid", "liquid", fill, radius_m=radius, height_m=0.15, wall_m=2e-3,
                      substance="hdpe")
    out = simulate_sensors(obj, held_motion(obj, 12.0, lateral_step_m=0.06), seed=1)
    ring = out.wrench[(out.stamps_ns > 2.0e9), 0]  # lateral force while the slosh rings down
    expected = physics.slosh_frequency(obj.inner_radius_m, obj.fill_height_m)
    assert 2.0 < expected < 5.0
    assert dominant_hz(ring, 100.0, 1.0, 8.0) == pytest.approx(expected, rel=0.06)


def test_sloshing_frequency_formula() -> None:
    # omega^2 = g xi / R tanh(xi h / R); deep limit sqrt(g xi / R) / 2 pi
    assert physics.slosh_frequency(0.04, 1.0) == pytest.approx(math.sqrt(9.81 * 1.8412 / 0.04) / (2 * math.pi))
    assert physics.slosh_frequency(0.04, 0.02) < physics.slosh_frequency(0.04, 0.08)
    assert physics.slosh_frequency(0.02, 0.08) > physics.slosh_frequency(0.04, 0.08)


def decay_time_s(audio: np.ndarray, rate: int, drop_db: float = 30.0) -> float:
    x = audio[:, 0].astype(np.float64)
    hop = rate // 200
    env = np.sqrt(np.convolve(x**2, np.ones(hop) / hop, mode="valid")[::hop])
    peak = int(np.argmax(env))
    after = np.flatnonzero(env[peak:] < env[peak] * 10 ** (-drop_db / 20))
    return float(after[0] * hop / rate) if after.size else float((env.size - peak) * hop / rate)


def test_metal_rings_longer_than_plastic() -> None:
    kw = dict(radius_m=0.032, height_m=0.12)
    metal = make_object("m", "metal", "rigid", "empty", "empty", wall_m=0.6e-3, substance="steel", **kw)
    plastic = make_object("p", "plastic", "rigid", "empty", "empty", wall_m=2.2e-3, substance="hdpe", **kw)
    imp = np.array([[0.2, 0.05, 2e-4, 0]])
    t_metal = decay_time_s(render_contact_audio(metal, imp, 2.0, seed=3), 44100)
    t_plastic = decay_time_s(render_contact_audio(plastic, imp, 2.0, seed=3), 44100)
    assert t_metal > 5 * t_plastic, (t_metal, t_plastic)


def band_energy(audio: np.ndarray, lo: float, hi: float, rate: int = 44100) -> float:
    x = audio[:, 0].astype(np.float64)
    spec = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(x.size, 1 / rate)
    return float(spec[(f >= lo) & (f < hi)].sum())


def test_deformable_tap_is_longer_and_softer() -> None:
    kw = dict(radius_m=0.032, height_m=0.14, substance="pet")
    rigid = make_object("r", "plastic", "rigid", "empty", "empty", wall_m=2.5e-3, **kw)
    soft = make_object("d", "plastic", "deformable", "empty", "empty", wall_m=0.3e-3, **kw)
    soft = replace(soft, empty_mass_kg=rigid.empty_mass_kg)  # same mass: only the wall differs
    a, b = physics.impact(rigid, 0.15, "table"), physics.impact(soft, 0.15, "table")
    assert b.duration_s > 3 * a.duration_s and b.peak_n < a.peak_n / 3
    # the softer contact excites a narrower band: a lower spectral centroid of the same-mode tap
    probe = replace(rigid, object_id="probe")
    hard_audio = render_contact_audio(probe, np.array([[0.1, a.impulse_ns, a.duration_s, 1]]), 0.6, seed=2)
    soft_audio = render_contact_audio(probe, np.array([[0.1, b.impulse_ns, b.duration_s, 1]]), 0.6, seed=2)
    silence = render_contact_audio(probe, np.zeros((0, 4)), 0.6, seed=2)
    hi = [band_energy(x, 2000, 10000) - band_energy(silence, 2000, 10000) for x in (hard_audio, soft_audio)]
    assert hi[0] > 0 and hi[1] < 0.05 * hi[0]


def test_static_load_grows_with_fill() -> None:
    base = make_object("load", "glass", "rigid", "empty", "empty", radius_m=0.035, height_m=0.14, wall_m=3e-3)
    loads = []
    for content, fill in (("empty", "empty"), ("liquid", "half"), ("liquid", "full")):
        obj = base.with_contents(content, fill, substance=None if content == "empty" else "water")
        out = simulate_sensors(obj, held_motion(obj, 4.0), seed=5)
        hold = out.stamps_ns > 2.0e9
        loads.append(-float(out.wrench[hold, 2].mean()))
        assert -out.wrench[hold, 2].mean() == pytest.approx(obj.total_mass_kg * 9.81, abs=1.5)
    assert loads[0] < loads[1] < loads[2]
    assert loads[2] - loads[0] > 0.8 * 9.81 * base.with_contents("liquid", "full", substance="water").content_mass_kg


def test_cavity_resonance_moves_with_air_volume() -> None:
    jar = make_object("cav", "glass", "rigid", "empty", "empty", radius_m=0.035, height_m=0.14, wall_m=3e-3,
                      neck_radius_m=0.033)
    f_empty = physics.cavity_frequency(jar)
    f_half = physics.cavity_frequency(jar.with_contents("liquid", "half"))
    f_full = physics.cavity_frequency(jar.with_contents("liquid", "full"))
    assert f_empty < f_half < f_full
    assert f_empty == pytest.approx(343 / (4 * (0.14 + 0.6 * 0.033)), rel=1e-6)
    bottle = replace(jar, neck_radius_m=0.009)  # narrow neck: Helmholtz, f ~ 1 / sqrt(V)
    v = [physics.cavity_frequency(bottle.with_contents("liquid", f)) for f in ("half", "full")]
    assert v[0] < v[1]
    # the rendered ceramic tap shows the cavity line where the formula puts it
    for obj in (jar, jar.with_contents("liquid", "full")):
        f_cav = physics.cavity_frequency(obj)
        audio = render_contact_audio(obj, np.array([[0.05, 0.05, 1e-3, 2]]), 0.5, seed=1).astype(np.float64)
        spec = np.abs(np.fft.rfft(audio[:, 0]))
        f = np.fft.rfftfreq(audio.shape[0], 1 / 44100)
        near = (f > 0.9 * f_cav) & (f < 1.1 * f_cav)
        away = (f > 1.3 * f_cav) & (f < 1.5 * f_cav)
        if not (np.abs(f[:, None] - np.r_[obj.modes[0].freq_hz, 1480.0][None]) < 0.2 * f_cav).any():
            assert spec[near].max() > 2 * np.median(spec[away])


def test_liquid_lowers_wall_modes_grains_damp_them() -> None:
    jar = make_object("wet", "metal", "rigid", "empty", "empty", radius_m=0.03, height_m=0.12, wall_m=0.5e-3,
                      substance="steel")
    dry = physics.content_modes(jar)
    wet = physics.content_modes(jar.with_contents("liquid", "full", substance="water"))
    grain = physics.content_modes(jar.with_contents("granular", "full", substance="beans"))
    assert np.all(wet.freq_hz < dry.freq_hz)
    assert np.all(grain.decay_s < 0.2 * dry.decay_s)


def test_labels_reach_sensors_only_through_physics() -> None:
    obj = make_object("lab", "plastic", "rigid", "liquid", "half", radius_m=0.03, height_m=0.12)
    relabelled = replace(obj, material="metal", rigidity="deformable", content="granular", fill="full")
    a = simulate_sensors(obj, held_motion(obj, 3.0, tilt_deg=20), seed=9)
    b = simulate_sensors(relabelled, held_motion(obj, 3.0, tilt_deg=20), seed=9)
    assert np.array_equal(a.audio, b.audio) and np.array_equal(a.wrench, b.wrench)


def test_squeeze_dents_thin_walls_only() -> None:
    soft = make_object("sq", "plastic", "deformable", "empty", "empty", radius_m=0.03, height_m=0.12)
    hard = make_object("sq", "plastic", "rigid", "empty", "empty", radius_m=0.03, height_m=0.12)
    closure = np.array([0.008])
    f_soft, d_soft = physics.squeeze(soft, closure)
    f_hard, d_hard = physics.squeeze(hard, closure)
    assert d_soft[0] > 2e-3 > d_hard[0] and f_hard[0] > f_soft[0]


def test_simulate_sensors_from_a_foreign_motion_with_ep_events() -> None:
    """What the franky driver does: a measured motion plus EP events -> a complete trial."""
    from tactilecli.recording.types import EpEvent

    obj = make_object("ext", "glass", "rigid", "liquid", "half", radius_m=0.03, height_m=0.12)
    n = 6 * MOTION_RATE
    t = np.arange(n) / MOTION_RATE
    z0 = obj.height_m - 0.025
    z = z0 + 0.03 * np.clip(t / 1.0, 0, 1)  # lift 3 cm, then tap 5 times from 2 s to 4.5 s
    tap = (t >= 2.0) & (t < 4.5)
    z[tap] = z0 + 0.03 * np.abs(np.cos(np.pi * (t[tap] - 2.0) / 0.5))
    motion = Motion(10**18, np.c_[np.full(n, 0.5), np.zeros(n), z],
                    np.repeat(np.diag([1.0, -1.0, -1.0])[None], n, axis=0), np.full(n, 2 * obj.radius_m - 1e-3))
    events = [EpEvent(10**18 + 2 * 10**9, "tap_table", "begin", 0), EpEvent(10**18 + 45 * 10**8, "tap_table", "end", 0)]
    out = simulate_sensors(obj, motion, events, seed=3, n_mics=2)
    assert out.wrench.shape == (600, 6) and out.velocity.shape == (600, 6) and out.audio.shape == (6 * 44100, 2)
    assert np.all(np.diff(out.stamps_ns) == 10_000_000) and out.audio_t0_ns == 10**18
    env = np.abs(out.audio[:, 0].astype(np.float64))
    quiet = env[int(1.2 * 44100):int(1.9 * 44100)].max()
    for k in range(5):  # each tap touches the table at 2.25 + 0.5 k s
        i = int((2.25 + 0.5 * k) * 44100)
        assert env[i - 400:i + 2000].max() > 5 * quiet
    assert simulate_sensors(obj, motion, events, seed=3).audio.tobytes() == out.audio.tobytes()
