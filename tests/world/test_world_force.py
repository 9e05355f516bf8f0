"""The force channel: stiffness-frame wrench beside the base-frame one, arcs that load the wrist,
velocity without lag, repetitions that are not copies of each other."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tactilecli.drivers.sim import SWING_PIVOT_M, _repetitions
from tactilecli.drivers.trials import capture_trial
from tactilecli.recording import read_recording
from tactilecli.world.objects import make_object
from tactilecli.world.sensors import MOTION_RATE, Motion, simulate_sensors
from tests.world.test_world_physics import held_motion


def _swing_window(rec) -> np.ndarray:  # type: ignore[no-untyped-def]
    t = rec.wrench.stamps_ns
    b, e = rec.events[0].t_ns, rec.events[1].t_ns
    return (t >= b) & (t < e)


def test_stiffness_frame_is_the_base_estimate_rotated() -> None:
    obj = make_object("kf", "glass", "rigid", "liquid", "half", radius_m=0.03, height_m=0.12)
    out = simulate_sensors(obj, held_motion(obj, 3.0, tilt_deg=30), seed=2)
    motion = held_motion(obj, 3.0, tilt_deg=30)
    R = motion.rotation[:: MOTION_RATE // 100][: out.wrench.shape[0]]
    assert np.allclose(out.wrench_k[:, :3], np.einsum("nji,nj->ni", R, out.wrench[:, :3]))
    assert np.allclose(out.wrench_k[:, 3:], np.einsum("nji,nj->ni", R, out.wrench[:, 3:]))
    # held still after the tilt, gravity turns with the wrist in K but not in the base frame
    late = out.stamps_ns > 2.2e9
    g_k = out.wrench_k[late, :3].mean(axis=0)
    tilt = np.radians(30)
    assert abs(g_k[1]) / np.linalg.norm(g_k) == pytest.approx(np.sin(tilt), abs=0.15)


def test_velocity_has_no_lag() -> None:
    obj = make_object("vl", "metal", "rigid", "empty", "empty", radius_m=0.03, height_m=0.12)
    n = 4 * MOTION_RATE
    t = np.arange(n) / MOTION_RATE
    p = np.zeros((n, 3))
    p[:, 2] = obj.height_m - 0.025 + 0.1 * np.clip(t, 0, 1)
    p[:, 0] = 0.05 * np.sin(2 * np.pi * 1.0 * t) * (t > 1.5)
    R = np.repeat(np.diag([1.0, -1.0, -1.0])[None], n, axis=0)
    out = simulate_sensors(obj, Motion(0, p, R, np.full(n, 2 * obj.radius_m - 1.5e-3)), seed=1)
    ts = out.stamps_ns / 1e9
    want = 0.05 * 2 * np.pi * np.cos(2 * np.pi * ts) * (ts > 1.51)
    sel = ts > 1.6
    lag = [np.mean((out.velocity[sel, 0] - np.interp(ts[sel] - d, ts, want)) ** 2) for d in (0.0, 0.05, 0.095)]
    assert np.argmin(lag) == 0 and np.sqrt(lag[0]) < 0.01


def test_repetitions_differ_and_phase_is_complete() -> None:
    rng = np.random.default_rng(3)
    phase, amp = _repetitions(3000, 3, rng)
    assert phase[0] == 0 and phase[-1] == pytest.approx(3.0) and np.all(np.diff(phase) > 0)
    assert amp[0] == pytest.approx(1.0) and amp[-1] == pytest.approx(1.0)
    peaks = [amp[int(k * 1000 + 500)] for k in range(3)]
    assert np.ptp(peaks) > 1e-3


@pytest.mark.slow
def test_arc_swing_loads_the_wrist_more_with_more_contents(tmp_path: Path) -> None:
    """Swing is an arc about the wrist: the tool point translates, the contents' inertia loads the
    wrist, so the swing's force swing grows with the content mass (same container, same seed)."""
    base = make_object("arc", "plastic", "rigid", "empty", "empty", radius_m=0.035, height_m=0.14, wall_m=2.5e-3)
    p2p = []
    for content, fill in (("empty", "empty"), ("solid", "full")):
        obj = base.with_contents(content, fill, substance=None if content == "empty" else "stone")
        rec = read_recording(capture_trial(obj, tmp_path / f"{content}.mcap", seed=7, eps="swing", preset="small"))
        sw = _swing_window(rec)
        assert rec.wrench_topic == "/franka/ee_wrench_k"
        p2p.append(float(np.ptp(rec.wrench.values[sw, :3], axis=0).max()))
        if content == "solid":
            m_extra = obj.content_mass_kg
    # the peak centripetal + tangential load of an arc of lever ~0.2 m at these rates is > 1 g
    assert p2p[1] - p2p[0] > 0.5 * m_extra * 9.81
    assert SWING_PIVOT_M > 0.1


def test_motor_noise_has_tonal_lines_that_follow_joint_speed() -> None:
    from tactilecli.world.audio import GEAR_RATIO, MOTOR_LINES, AudioEngine, Excitation

    obj = make_object("mt", "metal", "rigid", "empty", "empty", radius_m=0.03, height_m=0.12)
    n = 2 * 44100
    peaks = []
    for speed in (0.8, 1.6):
        eng = AudioEngine(obj, n_mics=1, seed=4)
        x = eng.render(n, Excitation.empty(), motor_env=np.full(n, 3.0, np.float32),
                       joint_speed=np.full(n, speed, np.float32))[:, 0].astype(np.float64)
        spec = np.abs(np.fft.rfft(x * np.hanning(n)))
        f = np.fft.rfftfreq(n, 1 / 44100)
        line = MOTOR_LINES[0] * GEAR_RATIO * speed / (2 * np.pi)
        near = np.abs(f - line) < 1.0
        side = (np.abs(f - line) > 5) & (np.abs(f - line) < 15)
        assert spec[near].max() > 10 * np.median(spec[side])
        peaks.append(float(f[near][np.argmax(spec[near])]))
    assert peaks[1] == pytest.approx(2 * peaks[0], rel=0.02)
