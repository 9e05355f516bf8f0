"""The real franky driver against franky-sim (MuJoCo, libfranka protocol on loopback).

A short schedule (grasp, one tap EP, a swing, release) runs through ``capture`` and is read back
by ``read_recording``: joint states at 100 Hz on the robot's clock, EP events, audio.
"""

from __future__ import annotations

import time
import wave

import numpy as np
import pytest

from tactilecli.drivers.audio_devices import WavMicrophone
from tactilecli.drivers.base import Procedure
from tactilecli.drivers.franky import FrankyConfig, FrankyRobot
from tactilecli.drivers.schedule import schedule_from_procedures
from tactilecli.drivers.session import capture
from tactilecli.errors import DriverError, SafetyError
from tactilecli.recording import read_recording

pytestmark = pytest.mark.slow

FAST = {"relative_dynamics_factor": 0.8}


def short_schedule() -> list[Procedure]:
    P = Procedure
    return [
        P("transit", 0, {"motion": "approach", "to": "table", "height_m": 0.0, "gripper": "open", "duration_s": 0.2}),
        P("transit", 1, {"motion": "grasp", "to": "table", "height_m": 0.0, "gripper": "closed", "duration_s": 0.2}),
        P("transit", 2, {"motion": "move", "to": "table", "height_m": 0.02, "gripper": "closed", "duration_s": 0.2}),
        P("tap_table", 3, {"lift_m": 0.02, "period_s": 0.5, "repetitions": 2, "duration_s": 1.0}),
        P("transit", 4, {"motion": "move", "to": "table", "height_m": 0.2, "gripper": "closed", "duration_s": 0.2}),
        P("swing", 5, {"amplitude_deg": 20.0, "period_s": 0.9, "repetitions": 1, "duration_s": 0.9}),
        P("transit", 6, {"motion": "release", "to": "table", "height_m": 0.2, "gripper": "open", "duration_s": 0.2}),
    ]


class ListSink:
    def __init__(self) -> None:
        self.joints: list[tuple[int, list[float]]] = []
        self.wrenches: list[int] = []
        self.twists: list[tuple[int, list[float]]] = []

    def joint_state(self, t_ns, names, position, velocity, effort) -> None:
        assert len(names) == len(position) == 8
        self.joints.append((t_ns, list(position)))

    def wrench(self, t_ns, force, torque) -> None:
        self.wrenches.append(t_ns)

    def twist(self, t_ns, linear, angular) -> None:
        self.twists.append((t_ns, list(linear)))


def _wav(path, seconds: float = 2.0) -> None:
    rng = np.random.default_rng(1)
    data = (rng.standard_normal((int(44100 * seconds), 2)) * 3000).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(44100)
        w.writeframes(data.tobytes())


def test_capture_on_franky_sim_reads_back(franky_sim, tmp_path) -> None:
    _wav(tmp_path / "mic.wav")
    robot = FrankyRobot(franky_sim.host, FrankyConfig.from_dict(FAST))
    mic = WavMicrophone(tmp_path / "mic.wav", clock=robot.clock_ns)
    out = tmp_path / "trial.mcap"
    sched = schedule_from_procedures(short_schedule())
    meta = {"tactilecli.object": {"object_id": "unknown"}, "tactilecli.trial": {"trial_id": "sim-0", "driver": "franky"}}
    capture(robot, mic, sched, out, metadata=meta)
    rec = read_recording(out)
    assert rec.joints is not None and rec.joints.names[:7] == tuple(f"fr3_joint{i}" for i in range(1, 8))
    dt = np.diff(rec.joints.stamps_ns) / 1e6
    assert np.median(dt) == pytest.approx(10.0, abs=0.5)  # 100 Hz on the robot clock
    assert dt.min() > 0
    span_s = (rec.joints.stamps_ns[-1] - rec.joints.stamps_ns[0]) / 1e9
    assert rec.joints.stamps_ns.shape[0] == pytest.approx(span_s * 100, rel=0.1)
    assert rec.wrench is not None and rec.wrench.values.shape[0] == rec.joints.stamps_ns.shape[0]
    assert np.allclose(rec.wrench.values, 0.0)  # franky-sim reports no external wrench
    assert rec.velocity is not None and np.abs(rec.velocity.values[:, 2]).max() > 0.01  # the taps move along z
    eps = [(e.ep, e.kind) for e in rec.events]
    assert eps == [("tap_table", "begin"), ("tap_table", "end"), ("swing", "begin"), ("swing", "end")]
    assert rec.audio is not None and rec.audio.channels == 2 and rec.audio.n_chunks > 10
    audio_s = rec.audio.samples.shape[0] / 44100  # the WAV is paced by the robot clock
    assert audio_s == pytest.approx(span_s, abs=0.1)
    # the gripper closed on the grasp (finger joint = half the width) and opened at release
    finger = rec.joints.position[:, 7]
    assert finger.min() < 0.035 and finger[-1] > 0.035
    trial = rec.metadata["tactilecli.trial"]
    assert trial["driver"] == "franky" and trial["robot_host"] == franky_sim.host
    assert "mic_clock_offset_ns" in trial


def test_refusal_happens_before_the_arm_moves(franky_sim) -> None:
    config = {"limits": {"max_joint_velocity_rad_s": 0.3}, "strict_eps": True}
    robot = FrankyRobot(franky_sim.host, FrankyConfig.from_dict(config))
    robot.connect()
    try:
        q0 = robot._q_now()
        with pytest.raises(SafetyError, match=r"swing.*max_joint_velocity_rad_s=0.3"):
            robot.execute(Procedure("swing", 0, {"amplitude_deg": 24.0, "period_s": 0.9, "repetitions": 3}), ListSink())
        assert np.allclose(robot._q_now(), q0, atol=1e-3)
    finally:
        robot.close()


def test_stop_interrupts_a_motion(franky_sim) -> None:
    import threading

    robot = FrankyRobot(franky_sim.host, FrankyConfig.from_dict({"relative_dynamics_factor": 0.05}))
    robot.connect()
    try:
        sink = ListSink()
        timer = threading.Timer(0.4, robot.stop)
        timer.start()
        t0 = time.monotonic()
        proc = Procedure("transit", 0, {"motion": "move", "to": "ceramic", "height_m": 0.1, "duration_s": 0.0})
        try:
            robot.execute(proc, sink)
        except DriverError:
            pass  # libfranka may report the preemption as an aborted motion
        assert time.monotonic() - t0 < 3.0  # a 0.05-speed move would take far longer
        # published while it ran; franky-sim stamps states in its own 1 kHz time, which a starved
        # machine advances far slower than the wall clock (7 states at 100 Hz in 0.4 s wall, once)
        stamps = [t for t, _ in sink.joints]
        assert len(stamps) >= 2 and stamps == sorted(set(stamps))
    finally:
        robot.close()


def test_connect_to_nothing_is_a_clear_error() -> None:
    robot = FrankyRobot("127.0.0.9")
    with pytest.raises(DriverError, match=r"robot 127.0.0.9: cannot connect"):
        robot.connect()


def test_world_augmented_capture_is_a_complete_trial(franky_sim, tmp_path) -> None:
    from tactilecli.drivers.franky import make_franky_driver

    config = {
        **FAST,
        "world": {"object": {"object_id": "jar-1", "material": "glass", "rigidity": "rigid", "content": "granular",
                             "fill": "half"}, "seed": 3},
    }
    robot, mic = make_franky_driver(franky_sim.host, "world", config)
    out = tmp_path / "world.mcap"
    meta = {"tactilecli.object": {"object_id": "jar-1"}, "tactilecli.trial": {"trial_id": "sim-world"}}
    capture(robot, mic, schedule_from_procedures(short_schedule()), out, metadata=meta)
    rec = read_recording(out)
    assert rec.wrench is not None and np.abs(rec.wrench.values[:, 2]).max() > 0.5  # the object's weight
    assert rec.audio is not None and np.abs(rec.audio.samples).max() > 0  # taps ring
    stamps = rec.audio.stamps_ns
    assert np.all(np.diff(stamps) > 0)
    assert rec.metadata["tactilecli.trial"]["driver"] == "franky+world"
