"""Every wait of the franky driver has a deadline: a motion that does not end, a hand that never
answers and a planner that rejects a motion fail with one line (or retry), never hang.

The motion deadline runs on franky-sim; the hand and the planner are libfranka objects whose
failures franky-sim cannot be made to produce on demand, so those tests give the driver
stand-ins with the same methods (``wait``/``get``, ``move``/``join_motion``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from tactilecli.drivers.base import Procedure
from tactilecli.drivers.franky import FrankyConfig, FrankyRobot
from tactilecli.drivers.franky import robot as franky_robot
from tactilecli.drivers.franky.plans import Squeeze
from tactilecli.errors import DriverError

from .test_hw_franky_sim import ListSink


def test_a_motion_past_its_deadline_stops_the_arm_with_one_line(franky_sim, monkeypatch) -> None:
    monkeypatch.setattr(franky_robot, "MOTION_TIMEOUT_S", 0.4)
    monkeypatch.setattr(franky_robot, "PLAN_RETRY_SETTLE_S", (0.05,))  # one retry, which overruns too
    robot = FrankyRobot(franky_sim.host, FrankyConfig.from_dict({"relative_dynamics_factor": 0.05}))
    robot.connect()
    try:
        sink = ListSink()
        t0 = time.monotonic()
        proc = Procedure("transit", 0, {"motion": "move", "to": "ceramic", "height_m": 0.1, "duration_s": 0.0})
        with pytest.raises(DriverError, match=r"procedure 0 \(transit\): the motion did not finish within 0.4 s "
                                              r"\(arm stopped\)"):
            robot.execute(proc, sink)
        assert time.monotonic() - t0 < 6.0  # a 0.05-speed move takes far longer
        # published while it ran; franky-sim stamps states in its own 1 kHz time, which a starved
        # machine advances far slower than the wall clock (7 states at 100 Hz in 0.4 s wall, once)
        stamps = [t for t, _ in sink.joints]
        assert len(stamps) >= 2 and stamps == sorted(set(stamps))
        time.sleep(1.0)  # the simulated arm comes to rest within about 0.6 s of the stop
        q = robot._q_now()
        time.sleep(0.5)
        assert np.allclose(robot._q_now(), q, atol=1e-3)  # stopped, not still on its way
    finally:
        robot.close()


class _Fut:
    """A gripper command's future: answers after ``answer_after`` polls (None: never)."""

    def __init__(self, result: Any = True, answer_after: int | None = 0) -> None:
        self.result, self.answer_after, self.polls = result, answer_after, 0

    def wait(self, timeout: float) -> bool:
        self.polls += 1
        return self.answer_after is not None and self.polls > self.answer_after

    def get(self) -> Any:
        if isinstance(self.result, Exception):
            raise self.result
        return self.result


class _Hand:
    def __init__(self, results: list[Any]) -> None:
        self.results = results
        self.width = 0.05
        self.grasps: list[float] = []
        self.stopped = 0

    def grasp_async(self, width: float, *_: Any, **__: Any) -> _Fut:
        self.grasps.append(width)
        r = self.results.pop(0)
        return r if isinstance(r, _Fut) else _Fut(r)

    def move_async(self, width: float, speed: float) -> _Fut:
        return _Fut(True)

    def stop(self) -> bool:
        self.stopped += 1
        return True


class _Arm:
    """The arm between motions: a state whose clock advances; ``move`` fails ``rejects`` times."""

    def __init__(self, rejects: int = 0, hangs: int = 0, coast: int | None = 0) -> None:
        self.ms = 0
        self.rejects = rejects
        self.hangs = hangs
        self.coast = coast  # state reads a rejected move keeps the arm moving (None: for good)
        self.coasting = 0
        self.stops = 0
        self.moves = 0
        self.has_errors = False

    @property
    def state(self) -> Any:
        self.ms += 1
        self.coasting = max(self.coasting - 1, 0) if self.coast is not None else self.coasting
        dq = [0.05 if self.coasting else 0.0] * 7
        return SimpleNamespace(time=SimpleNamespace(to_msec=lambda ms=self.ms: ms), O_F_ext_hat_K=[0.0] * 6,
                               q=[0.0] * 7, dq=dq, tau_J=[0.0] * 7, last_motion_errors="",
                               O_dP_EE_d=SimpleNamespace(linear=[0.0] * 3, angular=[0.0] * 3))

    def move(self, motion: Any, asynchronous: bool) -> None:
        self.moves += 1
        if self.coasting:  # Ruckig cannot synchronise from a start state still moving
            raise RuntimeError("libfranka: Motion planner failed with error code -111")
        if self.moves <= self.rejects:
            self.coasting = 1 if self.coast is None else self.coast
            raise RuntimeError("libfranka: Motion planner failed with error code -110")

    def join_motion(self, timeout: float) -> bool:
        if self.moves <= self.hangs and self.stops < self.moves:
            time.sleep(timeout)
            return False  # a motion that never ends until stopped
        return True

    def recover_from_errors(self) -> bool:
        return True

    def stop(self) -> None:
        self.stops += 1


class _Motion:
    def register_callback(self, cb: Any) -> None:
        pass


def _robot(hand: _Hand | None = None, arm: _Arm | None = None) -> tuple[FrankyRobot, Any]:
    robot = FrankyRobot("127.0.0.9")
    robot._robot, robot._gripper = arm or _Arm(), hand
    return robot, franky_robot._Publisher(robot, ListSink())


def test_a_hand_that_never_answers_fails_after_its_travel_time(monkeypatch) -> None:
    monkeypatch.setattr(franky_robot, "HAND_SLACK_S", 0.2)
    hand = _Hand([_Fut(answer_after=None)])
    robot, pub = _robot(hand)
    t0 = time.monotonic()
    with pytest.raises(DriverError, match=r"procedure 4 \(squeeze\): the Franka Hand did not finish the squeeze 1 "
                                          r"within 0.4 s \(hand stopped\)"):
        robot._squeeze("procedure 4 (squeeze)", Squeeze(depth_m=0.01, force_n=5.0, cycles=1, cycle_s=0.1), pub)
    assert 0.35 < time.monotonic() - t0 < 2.0  # 0.01 m at 0.05 m/s, plus the slack
    assert robot._hand_pending is not None  # left for stop(), which stops the hand and waits for it
    robot.stop()
    assert hand.stopped == 1


def test_a_squeeze_outside_its_window_is_commanded_once_more() -> None:
    hand = _Hand([False, True, True])
    robot, pub = _robot(hand)
    robot._squeeze("procedure 4 (squeeze)", Squeeze(depth_m=0.01, force_n=5.0, cycles=2, cycle_s=0.0), pub)
    assert hand.grasps == pytest.approx([0.04, 0.04, 0.04])  # cycle 1 twice, cycle 2 once


def test_a_squeeze_that_fails_twice_is_one_line() -> None:
    hand = _Hand([RuntimeError("libfranka gripper: Command failed!"), False])
    robot, pub = _robot(hand)
    with pytest.raises(DriverError, match=r"squeeze 1: grasp to 40.0 mm with 5.0 N failed twice \(outside its "
                                          r"window; width now 50.0 mm\)"):
        robot._squeeze("procedure 4 (squeeze)", Squeeze(depth_m=0.01, force_n=5.0, cycles=1, cycle_s=0.0), pub)


def test_a_rejected_plan_is_retried_after_settling(monkeypatch) -> None:
    monkeypatch.setattr(franky_robot, "PLAN_RETRY_SETTLE_S", (0.01, 0.02, 0.03))
    arm = _Arm(rejects=3)
    robot, pub = _robot(arm=arm)
    made: list[int] = []
    robot._move("procedure 2 (tap_cavity)", _Motion(), pub, lambda: made.append(1) or _Motion())
    assert arm.moves == 4 and len(made) == 3
    arm = _Arm(rejects=4)
    robot, pub = _robot(arm=arm)
    with pytest.raises(DriverError, match=r"procedure 2 \(tap_cavity\): motion aborted by the robot: libfranka: "
                                          r"Motion planner failed with error code -110"):
        robot._move("procedure 2 (tap_cavity)", _Motion(), pub, _Motion)
    assert arm.moves == 4
    arm = _Arm(rejects=1)
    robot, pub = _robot(arm=arm)
    with pytest.raises(DriverError, match="Motion planner failed"):  # no way to rebuild it: no retry
        robot._move("procedure 2 (tap_cavity)", _Motion(), pub)
    assert arm.moves == 1


def test_a_retry_waits_until_the_arm_is_at_rest(monkeypatch) -> None:
    monkeypatch.setattr(franky_robot, "PLAN_RETRY_SETTLE_S", (0.01,))
    arm = _Arm(rejects=1, coast=100)  # still moving for 100 state reads (about 0.2 s) after the reject
    robot, pub = _robot(arm=arm)
    robot._move("procedure 2 (tap_cavity)", _Motion(), pub, _Motion)
    assert arm.moves == 2 and arm.coasting == 0  # the one retry started from rest, and ran
    monkeypatch.setattr(franky_robot, "REST_WAIT_S", 0.05)
    arm = _Arm(rejects=1, coast=None)  # an arm that never reports rest: the retry goes after the bound
    robot, pub = _robot(arm=arm)
    t0 = time.monotonic()
    with pytest.raises(DriverError, match=r"motion aborted by the robot: libfranka: Motion planner failed with "
                                          r"error code -111"):
        robot._move("procedure 2 (tap_cavity)", _Motion(), pub, _Motion)
    assert arm.moves == 2 and time.monotonic() - t0 < 1.0


_STUCK = """
import sys, time
from tactilecli.drivers.franky import robot as franky_robot
from tests.hardware.test_hw_waits import _Arm, _robot

class StuckArm(_Arm):
    @property
    def state(self):
        if self.ms > 20:
            time.sleep(3600)  # a libfranka read that never returns
        return _Arm.state.fget(self)

franky_robot.STUCK_S = float(sys.argv[1])
robot, pub = _robot(arm=StuckArm())
robot._watchdog.arm("procedure 3 (tap_table)")
print("armed", flush=True)
with robot._ctrl_c:
    robot._idle(pub, 3600.0)
"""


def _stuck(tmp_path, stuck_s: float) -> subprocess.Popen[str]:
    script = tmp_path / "stuck.py"
    script.write_text(_STUCK)
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen([sys.executable, str(script), str(stuck_s)], cwd=root, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(root)})
    assert proc.stdout is not None and proc.stdout.readline() == "armed\n"
    return proc


def test_a_call_that_never_returns_ends_the_process_with_one_line(tmp_path) -> None:
    t0 = time.monotonic()
    proc = _stuck(tmp_path, 1.0)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and time.monotonic() - t0 < 30
    assert err.splitlines() == [err.strip()]  # one line, no traceback
    assert err.startswith("error: robot 127.0.0.9: procedure 3 (tap_table): a libfranka call (Robot.state) has not "
                          "returned for 1 s: the robot or the hand stopped answering; exiting")


def test_ctrl_c_during_a_call_that_never_returns_ends_the_process_in_seconds(tmp_path) -> None:
    proc = _stuck(tmp_path, 3600.0)
    time.sleep(0.5)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and time.monotonic() - t0 < 10
    assert "procedure 3 (tap_table): interrupted, and a libfranka call (Robot.state) has not returned" in err
    assert len(err.strip().splitlines()) == 1


def test_a_motion_that_overruns_its_planned_time_is_stopped_and_retried(monkeypatch) -> None:
    """franky-sim on a starved CI machine left a 3 s tap_cavity path running for good (the
    capture sat in it until the test's timeout): a path with a known duration gets 3 x that + 5 s."""
    monkeypatch.setattr(franky_robot, "PLAN_RETRY_SETTLE_S", (0.01, 0.02))
    arm = _Arm(hangs=1)
    robot, pub = _robot(arm=arm)
    t0 = time.monotonic()
    robot._move("procedure 14 (tap_cavity)", _Motion(), pub, _Motion, duration_s=0.1)
    assert 5.3 < time.monotonic() - t0 < 8.0  # 3 x 0.1 + 5 s, then the retry ends at once
    assert arm.moves == 2 and arm.stops == 1
    arm = _Arm(hangs=3)
    robot, pub = _robot(arm=arm)
    monkeypatch.setattr(franky_robot, "MOTION_TIMEOUT_S", 0.2)  # caps the planned-time deadline
    with pytest.raises(DriverError, match=r"procedure 14 \(tap_cavity\): the motion did not finish within 0.2 s"):
        robot._move("procedure 14 (tap_cavity)", _Motion(), pub, _Motion, duration_s=0.1)
    assert arm.moves == 3 and arm.stops == 3
