"""The :class:`~tactilecli.drivers.base.Robot` protocol on franky (libfranka): a real FR3/Panda.

State is read at the robot's control rate (1 kHz, franky's motion callback, or the robot state
between motions) and published at ``publish_hz`` (100 Hz): ``/franka/joint_states`` (7 arm
joints + ``fr3_finger_joint1`` = half the gripper width), ``/franka/ee_wrench`` (libfranka's
``O_F_ext_hat_K``, base frame, the mean of the 1 kHz samples since the last message: a boxcar
against aliasing) and ``/franka/ee_velocity`` (``J(q) dq`` at the end effector from the robot's
own model, base frame).

Clock: ``clock_ns`` is the robot's own time (``RobotState.time``, 1 ms resolution) plus the UNIX
time at connect, so stamps are absolute and follow the robot, not the host.

EP settings beyond the limits: unless ``strict_eps`` is set, an EP whose drawn setting the
safety check refuses runs the nearest feasible setting (``plans.feasible_procedure``); ``check``
prints one ``warning:`` line per adjusted EP (``warn``), ``executed_params`` gives the capture
session what runs (recorded in the EP events) and ``facts`` lists every adjustment
(``ep_adjustments``, JSON) for the trial metadata.

Threads: franky runs motions in its control thread; the callback only appends states to a list
under a lock. ``execute`` (the session's thread) waits on the motion in 10 ms slices and
publishes, so the sink is called from one thread only.

Gripper commands run in a libfranka thread per command (franky's ``*_async``) that holds a raw
pointer to the ``Gripper`` and reads its connection until the hand answers. The ``Gripper`` must
therefore outlive every command it started: ``stop`` stops the hand and waits for the pending
command to end (a real Franka Hand answers a stopped command at once, as aborted) before
``close`` lets the ``Gripper`` go. A server that never answers the stopped command (franky-sim
drops it) leaves that thread reading for good; then the ``Gripper`` and the command are kept for
the life of the process (one ``warning:`` line), since freeing the ``Gripper`` frees the
connection under the thread (a SIGSEGV, seen at exit after Ctrl-C during a grasp) and freeing
the command's future joins the thread (a hang).
"""

from __future__ import annotations

import ctypes
import ipaddress
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from tactilecli.drivers.base import Procedure, StateSink
from tactilecli.drivers.franky.config import FrankyConfig
from tactilecli.drivers.franky.plans import (
    CARRY_HEIGHT_M,
    Adjustment,
    CartesianPath,
    Gripper,
    Hold,
    JointSweep,
    MoveTo,
    Squeeze,
    Step,
    check_plan,
    feasible_procedure,
    plan_procedure,
    station_target,
)
from tactilecli.errors import DriverError, SafetyError

__all__ = ["ARM_JOINTS", "FINGER_JOINT", "FrankyRobot", "JOINT_NAMES"]

ARM_JOINTS: tuple[str, ...] = tuple(f"fr3_joint{i}" for i in range(1, 8))
FINGER_JOINT = "fr3_finger_joint1"
JOINT_NAMES: tuple[str, ...] = (*ARM_JOINTS, FINGER_JOINT)

#: how long ``stop`` waits for a stopped gripper command to end (a real hand answers at once)
HAND_STOP_WAIT_S = 2.0
#: a gripper command that has not ended this long after its travel at the commanded speed is
#: given up (s): the hand is stopped and the procedure fails with one line, instead of waiting
#: for good on a hand (or simulator) that dropped the command
HAND_SLACK_S = 5.0
#: the longest one franky motion may run before the arm is stopped and the procedure fails (s);
#: an EP's longest motion, a station move at relative_dynamics_factor 0.1, takes under 20 s
MOTION_TIMEOUT_S = 60.0
#: settling pauses (s) before each retry of a motion the planner rejected: Ruckig fails to
#: synchronise a motion whose start state is still moving (franky-sim on a starved machine
#: left the arm settling after a tap; seen as "Motion planner failed with error code -110")
PLAN_RETRY_SETTLE_S = (0.2, 0.5, 1.0)
#: after its settling pause a retry also waits, up to :data:`REST_WAIT_S`, until every joint is
#: slower than this (rad/s): a stopped arm still decelerating (franky-sim takes about 0.6 s from
#: a slow move) gives Ruckig a moving start state it may fail to synchronise (seen as -111)
REST_DQ_RAD_S = 0.005
REST_WAIT_S = 2.0
#: a libfranka call that has not returned for this long while a procedure runs ends the process
#: with one line (see :class:`_Watchdog`); the driver's own waits return every 2-10 ms
STUCK_S = 30.0
#: (Gripper, future) pairs whose command never ended: kept until the process exits (see above)
_KEPT_FOR_PROCESS: list[tuple[Any, Any]] = []
# pinned so that interpreter finalisation never frees it (and with it the Gripper or the future)
ctypes.pythonapi.Py_IncRef(ctypes.py_object(_KEPT_FOR_PROCESS))


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


def _import_franky() -> Any:
    try:
        import franky
    except ImportError as exc:  # pragma: no cover - franky-control is a dependency
        raise DriverError(f"franky driver: cannot import franky ({exc}); install franky-control") from exc
    return franky


class _Watchdog:
    """Ends the process when a libfranka call made while a procedure runs never returns.

    libfranka waits for a TCP answer without a deadline (``tcpBlockingReceiveResponse``), and a
    robot, hand or simulator that drops one leaves the call, and with it the capture, blocked
    for good, deaf to Ctrl-C (a clean-clone CI run sat 15 min in one such read). Python cannot
    interrupt a blocked C++ call, so a thread watches the beats the driver's loops give (every
    few milliseconds while they run) and, after :data:`STUCK_S` without one (3 s once Ctrl-C was
    pressed), writes one ``error:`` line naming the procedure and the call and exits with code 1.
    The recording being written stays a ``.partial`` file; the robot's own reflexes hold or stop
    the arm when its connection ends.
    """

    def __init__(self, host: str) -> None:
        self.host = host
        self.what = ""
        self.where = ""
        self.ctrl_c = False
        self._beat = time.monotonic()
        self._armed = False
        self._thread: threading.Thread | None = None
        self._cond = threading.Condition()

    def arm(self, what: str) -> None:
        with self._cond:
            self.what, self.ctrl_c = what, False
            self._beat = time.monotonic()
            self._armed = True
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="franky-watchdog", daemon=True)
                self._thread.start()
            self._cond.notify()

    def disarm(self) -> None:
        with self._cond:
            self._armed = False

    def beat(self, where: str) -> None:
        self.where = where
        self._beat = time.monotonic()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._armed:
                    self._cond.wait()
            time.sleep(0.2)
            limit = 3.0 if self.ctrl_c else STUCK_S
            stuck = time.monotonic() - self._beat
            if self._armed and stuck > limit:
                cause = "interrupted, and a" if self.ctrl_c else "a"
                sys.stderr.write(f"error: robot {self.host}: {self.what}: {cause} libfranka call ({self.where}) has "
                                 f"not returned for {stuck:.0f} s: the robot or the hand stopped answering; exiting\n")
                sys.stderr.flush()
                os._exit(1)


class _CtrlC:
    """SIGINT turned into a flag while a procedure runs, raised as KeyboardInterrupt by our loops.

    franky's blocking calls (``join_motion``) run Python's signal handlers themselves
    (``PyErr_CheckSignals``) and can swallow the KeyboardInterrupt the default handler raises
    there: a Ctrl-C then went unnoticed and the schedule ran to its end (seen under load in the
    Ctrl-C test). Our handler only sets a flag, which the motion and idle loops check.
    """

    def __init__(self, watchdog: _Watchdog | None = None) -> None:
        self.hit = False
        self.watchdog = watchdog
        self._prev: Any = None

    def __enter__(self) -> _CtrlC:
        self.hit = False
        if threading.current_thread() is threading.main_thread():
            self._prev = signal.signal(signal.SIGINT, self._on_sigint)
        return self

    def _on_sigint(self, signum: int, frame: Any) -> None:
        self.hit = True
        if self.watchdog is not None:
            self.watchdog.ctrl_c = True

    def check(self) -> None:
        if self.hit:
            raise KeyboardInterrupt

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if self._prev is not None:
            signal.signal(signal.SIGINT, self._prev)
            self._prev = None
        if self.hit and exc_type is None:
            raise KeyboardInterrupt


class _Publisher:
    """Decimates 1 kHz robot states to the publishing rate and writes them to a sink."""

    def __init__(self, robot: FrankyRobot, sink: StateSink) -> None:
        self.robot = robot
        self.sink = sink
        self.period_ns = int(round(1e9 / robot.config.publish_hz))
        self.next_ns: int | None = robot._next_publish_ns
        self.f_sum = np.zeros(6)
        self.f_n = 0
        self.last_ms = -1

    def feed(self, states: Sequence[Any]) -> None:
        for state in states:
            ms = int(state.time.to_msec())
            if ms <= self.last_ms:
                continue
            self.last_ms = ms
            self.f_sum += np.asarray(state.O_F_ext_hat_K, dtype=np.float64)
            self.f_n += 1
            t_ns = self.robot._epoch_ns + ms * 1_000_000
            if self.robot.on_state is not None:
                self.robot.on_state(t_ns, state)
            if self.next_ns is None or t_ns >= self.next_ns:
                self._publish(t_ns, state)
                base = t_ns if self.next_ns is None else self.next_ns
                self.next_ns = base + self.period_ns * max(1, (t_ns - base) // self.period_ns + 1)
        self.robot._next_publish_ns = self.next_ns

    def _publish(self, t_ns: int, state: Any) -> None:
        q = np.asarray(state.q, dtype=np.float64)
        dq = np.asarray(state.dq, dtype=np.float64)
        tau = np.asarray(state.tau_J, dtype=np.float64)
        half_width = self.robot._gripper_width() / 2.0
        self.sink.joint_state(
            t_ns, JOINT_NAMES, [*q.tolist(), half_width], [*dq.tolist(), 0.0], [*tau.tolist(), 0.0]
        )
        f = self.f_sum / max(self.f_n, 1)
        self.f_sum[:] = 0.0
        self.f_n = 0
        self.sink.wrench(t_ns, f[:3].tolist(), f[3:].tolist())
        twist = self.robot._ee_twist(state)
        self.sink.twist(t_ns, twist[:3].tolist(), twist[3:].tolist())


class FrankyRobot:
    """A Franka arm with a Franka Hand, driven through franky.

    ``host``: the FCI address (the robot's control-box IP, or a loopback address where
    franky-sim listens). Raises DriverError for connection and motion failures and SafetyError
    for procedures that exceed ``config.limits``.
    """

    name = "franky"

    def __init__(self, host: str, config: FrankyConfig | None = None) -> None:
        if not host:
            raise DriverError("--robot: empty address (expected the robot's FCI IP, e.g. 172.16.0.2)")
        self.host = host
        self.config = config or FrankyConfig()
        self._franky: Any = None
        self._robot: Any = None
        self._gripper: Any = None
        self._epoch_ns = 0
        self._plan_xyz: tuple[float, float, float] | None = None
        self._quat0: np.ndarray | None = None
        self._lock = threading.Lock()
        self._watchdog = _Watchdog(host)
        self._ctrl_c = _CtrlC(self._watchdog)
        self._buffer: list[Any] = []
        self._next_publish_ns: int | None = None
        self._width_cache = 0.0
        self._width_read_ns = 0
        self._recoveries = 0
        self._server_version = ""
        #: called with (t_ns, state) for every robot state read (1 kHz in motion); WorldAugmentedRobot
        self.on_state: Callable[[int, Any], None] | None = None
        #: where the one line per adjusted EP goes (stderr by default)
        self.warn: Callable[[str], None] = lambda line: print(f"warning: {line}", file=sys.stderr, flush=True)
        self._adjusted: dict[int, tuple[Procedure, Adjustment]] = {}  # procedure index -> (what runs, why)
        self._warned: set[int] = set()
        self._hand_pending: Any = None  # the future of the gripper command in flight
        self._hand_unanswered: Any = None  # a stopped command's future that did not end

    # -- protocol -----------------------------------------------------------------------------

    def connect(self) -> None:
        franky = self._franky = _import_franky()
        cfg = self.config
        realtime = cfg.realtime or ("ignore" if _is_loopback(self.host) else "enforce")
        rt = franky.RealtimeConfig.Ignore if realtime == "ignore" else franky.RealtimeConfig.Enforce
        try:
            robot = franky.Robot(self.host, realtime_config=rt, relative_dynamics_factor=1.0)
        except franky.RealtimeException as exc:
            raise DriverError(
                f"robot {self.host}: {exc}; use a PREEMPT_RT kernel or set \"realtime\": \"ignore\" in --driver-config"
            ) from exc
        except franky.IncompatibleVersionException as exc:
            raise DriverError(f"robot {self.host}: {exc} (franky-control's libfranka does not match the robot's system version)") from exc
        except Exception as exc:  # franky.NetworkException and friends
            raise DriverError(
                f"robot {self.host}: cannot connect ({type(exc).__name__}: {exc}); check the FCI address, the cable "
                "and that FCI is activated in Desk (docs/hardware.md)"
            ) from exc
        self._robot = robot
        try:
            if robot.has_errors:
                self._recover("connect")
            robot.set_collision_behavior(list(cfg.collision_torque_nm), list(cfg.force_thresholds))
            lim = cfg.limits
            robot.joint_velocity_limit.set(list(lim.max_joint_velocity_rad_s))
            robot.joint_acceleration_limit.set(list(lim.max_joint_acceleration_rad_s2))
            robot.translation_velocity_limit.set(lim.max_ee_velocity_m_s)
            robot.translation_acceleration_limit.set(lim.max_ee_acceleration_m_s2)
            state = robot.state
            self._epoch_ns = time.time_ns() - int(state.time.to_msec()) * 1_000_000
            self._quat0 = np.asarray(state.O_T_EE.quaternion, dtype=np.float64)
        except Exception as exc:
            raise DriverError(f"robot {self.host}: setting collision behaviour and limits failed: {exc}") from exc
        if cfg.gripper:
            try:
                self._gripper = franky.Gripper(self.host)
                self._server_version = str(self._gripper.server_version)
            except Exception as exc:
                raise DriverError(
                    f"robot {self.host}: cannot reach the Franka Hand ({exc}); set \"gripper\": false if none is attached"
                ) from exc
        self._plan_xyz = None

    def clock_ns(self) -> int:
        robot = self._require()
        return self._epoch_ns + int(robot.state.time.to_msec()) * 1_000_000

    def check(self, procedure: Procedure) -> None:
        """Refuse a procedure before it moves, or (not ``strict_eps``) settle the nearest feasible
        setting of an adjustable EP and print one warning line. Successive calls follow the planned
        path, so a whole schedule can be checked up front; before connect, joint ranges are not
        checked."""
        q_now = self._q_now() if self._plan_xyz is None or self._plan_xyz == self._xyz_now() else None
        xyz_now = self._plan_xyz if self._plan_xyz is not None else self._xyz_now()
        run = self._settle(procedure, q_now=q_now, xyz_now=xyz_now)
        self._plan_xyz = check_plan(
            run,
            plan_procedure(run),
            self.config.limits,
            q_now=q_now,
            station_xyz=self._stations(),
            xyz_now=xyz_now,
        )

    def executed_params(self, procedure: Procedure) -> dict[str, Any] | None:
        """What ``execute`` runs where it differs from the drawn setting: the executed values, the
        drawn ones as ``drawn_<key>`` and ``adjusted`` (the changed key); None when unchanged."""
        hit = self._adjusted.get(procedure.index)
        if hit is None or hit[1].ep != procedure.ep:
            return None
        adj = hit[1]
        return {**adj.executed, **{f"drawn_{k}": v for k, v in adj.drawn.items()}, "adjusted": adj.changed}

    def adjustments(self) -> list[Adjustment]:
        """Every adjustment settled so far, in procedure order."""
        return [self._adjusted[i][1] for i in sorted(self._adjusted)]

    def _stations(self) -> dict[str, tuple[float, float, float] | None]:
        return {n: s.xyz for n, s in self.config.stations.items()}

    def _settle(self, procedure: Procedure, *, q_now: list[float] | None,
                xyz_now: tuple[float, float, float] | None) -> Procedure:
        """The procedure that runs for ``procedure`` (itself, or its nearest feasible setting)."""
        if self.config.strict_eps:
            return procedure
        run, adj = feasible_procedure(procedure, self.config.limits, q_now=q_now, station_xyz=self._stations(),
                                      xyz_now=xyz_now)
        if adj is None:
            self._adjusted.pop(procedure.index, None)
            return procedure
        self._adjusted[procedure.index] = (run, adj)
        if procedure.index not in self._warned:
            self._warned.add(procedure.index)
            self.warn(adj.line())
        return run

    def execute(self, procedure: Procedure, sink: StateSink) -> None:
        self._require()
        q_now, xyz_now = self._q_now(), self._xyz_now()
        hit = self._adjusted.get(procedure.index)
        run = procedure
        if hit is not None and hit[1].ep == procedure.ep and not self.config.strict_eps:
            run = hit[0]  # settled by check(); verified below on the measured state
            try:
                check_plan(run, plan_procedure(run), self.config.limits, q_now=q_now, station_xyz=self._stations(),
                           xyz_now=xyz_now)
            except SafetyError:
                run = self._settle(procedure, q_now=q_now, xyz_now=xyz_now)
        else:
            run = self._settle(procedure, q_now=q_now, xyz_now=xyz_now)
        procedure = run
        steps = plan_procedure(procedure)
        check_plan(
            procedure,
            steps,
            self.config.limits,
            q_now=q_now,
            station_xyz=self._stations(),
            xyz_now=xyz_now,
        )
        pub = _Publisher(self, sink)
        what = f"procedure {procedure.index} ({procedure.ep})"
        t0 = time.monotonic()
        self._watchdog.arm(what)
        try:
            with self._ctrl_c:
                for step in steps:
                    self._ctrl_c.check()
                    self._run_step(what, step, pub, t0)
        except BaseException:
            self.stop()
            raise
        finally:
            self._watchdog.disarm()
            self._plan_xyz = None

    def stop(self) -> None:
        if self._robot is not None:
            self._watchdog.beat("Robot.stop")
            try:
                self._robot.stop()
            except Exception:
                pass
        if self._gripper is not None:
            self._watchdog.beat("Gripper.stop")
            try:
                self._gripper.stop()
            except Exception:
                pass
            self._end_hand_command()

    def close(self) -> None:
        self._watchdog.arm("closing the connection")
        try:
            self.stop()
        finally:
            self._watchdog.disarm()
        if self._hand_unanswered is not None and self._gripper is not None:
            _KEPT_FOR_PROCESS.append((self._gripper, self._hand_unanswered))
            self.warn(f"robot {self.host}: the Franka Hand did not answer the stopped gripper command within "
                      f"{HAND_STOP_WAIT_S:g} s; its connection stays open until this process exits")
        self._hand_unanswered = None
        self._gripper = None
        self._robot = None

    def _end_hand_command(self) -> None:
        """After ``Gripper.stop``: wait for the command in flight to end, so that its libfranka
        thread no longer uses the Gripper (see the module notes)."""
        fut, self._hand_pending = self._hand_pending, None
        if fut is None:
            return
        try:
            done = bool(fut.wait(HAND_STOP_WAIT_S))
        except Exception:
            done = False
        if not done:
            self._hand_unanswered = fut
            return
        try:
            fut.get()  # a stopped command ends as aborted (CommandException) or False
        except Exception:
            pass

    def _await_hand(self, pub: _Publisher, fut: Any, what: str, command: str, travel_m: float, speed_m_s: float) -> None:
        """Publish while the gripper command ``fut`` runs, for at most its travel time plus
        :data:`HAND_SLACK_S`; it stays pending for ``stop`` if interrupted or given up."""
        timeout_s = abs(travel_m) / max(speed_m_s, 1e-3) + HAND_SLACK_S
        self._hand_pending = fut
        if not self._idle(pub, timeout_s, until=lambda _state: bool(fut.wait(0.0))):
            raise DriverError(f"{what}: the Franka Hand did not finish the {command} within {timeout_s:.1f} s "
                              f"(hand stopped); is the hand connected and not blocked?")
        self._hand_pending = None

    def facts(self) -> Mapping[str, str]:
        import importlib.metadata as md

        try:
            version = md.version("franky-control")
        except md.PackageNotFoundError:  # pragma: no cover
            version = "unknown"
        return {
            "driver": "franky",
            "robot_host": self.host,
            "franky_version": version,
            "gripper_server_version": self._server_version,
            "clock": "robot time (RobotState.time, 1 ms) + UNIX time at connect",
            "clock_epoch_ns": str(self._epoch_ns),
            "publish_hz": str(self.config.publish_hz),
            "error_recoveries": str(self._recoveries),
            "config": json.dumps(self.config.to_dict(), sort_keys=True),
            "strict_eps": "true" if self.config.strict_eps else "false",
            "ep_adjustments": json.dumps([a.to_dict() for a in self.adjustments()], sort_keys=True),
        }

    # -- helpers ------------------------------------------------------------------------------

    def _require(self) -> Any:
        if self._robot is None:
            raise DriverError(f"robot {self.host}: not connected (call connect() first)")
        return self._robot

    def _q_now(self) -> list[float] | None:
        if self._robot is None:
            return None
        return [float(v) for v in self._robot.state.q]

    def _xyz_now(self) -> tuple[float, float, float] | None:
        if self._robot is None:
            return None
        t = self._robot.state.O_T_EE.translation
        return (float(t[0]), float(t[1]), float(t[2]))

    def ee_pose(self, state: Any) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position (m) [shape=(3,)] and quaternion xyzw [shape=(4,)] in the base frame."""
        pose = state.O_T_EE
        return np.asarray(pose.translation, dtype=np.float64), np.asarray(pose.quaternion, dtype=np.float64)

    def _ee_twist(self, state: Any) -> np.ndarray:
        """Measured end-effector twist [shape=(6,)]: J(q) dq with the robot's own model."""
        franky = self._franky
        try:
            jac = self._robot.model.zero_jacobian(franky.Frame.EndEffector, state)
            return np.asarray(jac, dtype=np.float64) @ np.asarray(state.dq, dtype=np.float64)
        except Exception:
            tw = state.O_dP_EE_d
            return np.concatenate([np.asarray(tw.linear), np.asarray(tw.angular)]).astype(np.float64)

    def _gripper_width(self) -> float:
        if self._gripper is None:
            return 0.0
        now = time.monotonic_ns()
        if now - self._width_read_ns >= 9_000_000:  # at most ~100 reads/s (each is a network read)
            self._watchdog.beat("Gripper.width")
            try:
                self._width_cache = float(self._gripper.width)
            except Exception:
                pass
            self._width_read_ns = now
        return self._width_cache

    def _recover(self, what: str) -> None:
        self._watchdog.beat("Robot.recover_from_errors")
        try:
            ok = bool(self._robot.recover_from_errors())
        except Exception as exc:
            raise DriverError(f"robot {self.host}: {what}: automatic error recovery failed: {exc}") from exc
        if not ok:
            raise DriverError(f"robot {self.host}: {what}: automatic error recovery failed; clear the error in Desk")
        self._recoveries += 1

    def _callback(self, state: Any, *_: Any) -> None:
        with self._lock:
            self._buffer.append(state)

    def _drain(self) -> list[Any]:
        with self._lock:
            out, self._buffer = self._buffer, []
        return out

    # -- steps --------------------------------------------------------------------------------

    def _run_step(self, what: str, step: Step, pub: _Publisher, t0: float) -> None:
        franky = self._franky
        if isinstance(step, Hold):
            self._idle(pub, step.until_s - (time.monotonic() - t0))
        elif isinstance(step, MoveTo):
            station = self.config.stations[step.station]
            rdf = self.config.relative_dynamics_factor

            def station_motion() -> Any:  # absolute targets: a retry goes to the same place
                if station.q is not None:
                    return franky.JointMotion(list(station.q), relative_dynamics_factor=rdf)
                targets = []
                if step.via_hover:
                    targets.append(station_target(station.xyz, CARRY_HEIGHT_M))
                targets.append(station_target(station.xyz, step.height_m))
                wps = [
                    franky.CartesianWaypoint(franky.Affine(list(xyz or ()), self._quat0), franky.ReferenceType.Absolute)
                    for xyz in targets
                ]
                return franky.CartesianWaypointMotion(wps, relative_dynamics_factor=rdf)

            self._move(what, station_motion(), pub, station_motion)
        elif isinstance(step, Gripper):
            self._hand(what, step.action, pub)
        elif isinstance(step, JointSweep):
            def sweep() -> Any:
                # plan from the desired (commanded) state: the motion generator starts there
                q0 = np.asarray(self._robot.state.q_d, dtype=np.float64)
                wps = []
                for offset, t in step.waypoints():
                    q = q0.copy()
                    q[step.joint] += offset
                    wps.append(franky.JointWaypoint(q.tolist(), minimum_time=franky.Duration(int(round(t * 1000)))))
                return franky.JointWaypointMotion(wps, relative_dynamics_factor=1.0)

            self._move(what, sweep(), pub, sweep, duration_s=sum(t for _, t in step.waypoints()))
        elif isinstance(step, CartesianPath):
            def path() -> Any:
                start = self._robot.state.O_T_EE_d
                p0 = np.asarray(start.translation, dtype=np.float64)
                quat = np.asarray(start.quaternion, dtype=np.float64)
                wps = [
                    franky.CartesianWaypoint(
                        franky.Affine((p0 + np.asarray(off)).tolist(), quat),
                        franky.ReferenceType.Absolute,
                        minimum_time=franky.Duration(int(round(t * 1000))),
                    )
                    for off, t in step.waypoints
                ]
                return franky.CartesianWaypointMotion(wps, relative_dynamics_factor=1.0)

            p_start = np.asarray(self._robot.state.O_T_EE_d.translation, dtype=np.float64)

            def back() -> Any:
                return franky.CartesianMotion(franky.Affine(p_start.tolist(), self._quat0), franky.ReferenceType.Absolute,
                                              relative_dynamics_factor=self.config.relative_dynamics_factor)

            def path_again() -> Any:
                # a retry starts from where the first try left the arm: back to the start first
                self._move(what, back(), pub, back)
                return path()

            self._move(what, path(), pub, path_again, duration_s=sum(t for _, t in step.waypoints))
        elif isinstance(step, Squeeze):
            self._squeeze(what, step, pub)
        else:  # pragma: no cover - plan_procedure only makes the steps above
            raise AssertionError(step)

    def _hand(self, what: str, action: str, pub: _Publisher) -> None:
        g = self._gripper
        if g is None:
            return  # no hand attached: the object is fixed to the flange
        gc = self.config.grasp
        width0 = self._gripper_width()
        if action == "open":
            fut = g.move_async(gc.open_width_m, gc.speed_m_s)
            travel = gc.open_width_m - width0
        else:
            fut = g.grasp_async(gc.width_m, gc.speed_m_s, gc.force_n, epsilon_inner=gc.tolerance_m, epsilon_outer=gc.tolerance_m)
            travel = max(width0, gc.open_width_m)
        self._await_hand(pub, fut, what, f"gripper {action}", travel, gc.speed_m_s)
        try:
            ok = fut.get()
        except Exception as exc:
            raise DriverError(f"{what}: gripper {action} failed: {exc}") from exc
        if not ok:
            raise DriverError(
                f"{what}: gripper {action} failed (width {float(g.width) * 1000:.1f} mm; grasp expects "
                f"{gc.width_m * 1000:.0f} ± {gc.tolerance_m * 1000:.0f} mm, driver config 'grasp')"
            )

    def _move(self, what: str, motion: Any, pub: _Publisher, make: Callable[[], Any] | None = None,
              duration_s: float | None = None) -> None:
        """Run one franky motion, publishing as it goes, for at most ``3 * duration_s + 5`` s
        (its planned duration) or :data:`MOTION_TIMEOUT_S` when that is not known. A motion the
        planner rejects (Ruckig, "Motion planner failed") or that overruns its deadline is
        stopped and retried after the arm settled for each of :data:`PLAN_RETRY_SETTLE_S` in
        turn, with ``make()`` building a fresh motion (franky motions run once); without
        ``make`` it fails at once."""
        robot = self._robot
        settles = list(PLAN_RETRY_SETTLE_S) if make is not None else []
        limit_s = MOTION_TIMEOUT_S if duration_s is None else min(MOTION_TIMEOUT_S, 3.0 * duration_s + 5.0)
        while True:
            if robot.has_errors:
                self._recover(what)
            motion.register_callback(self._callback)
            self._drain()
            deadline = time.monotonic() + limit_s
            overran = False
            try:
                self._watchdog.beat("Robot.move")
                robot.move(motion, asynchronous=True)
                while not robot.join_motion(0.01):
                    self._ctrl_c.check()
                    self._watchdog.beat("Robot.join_motion")
                    pub.feed(self._drain())
                    if time.monotonic() > deadline:
                        overran = True
                        break
            except Exception as exc:
                pub.feed(self._drain())
                if settles and make is not None and "planner failed" in str(exc):
                    motion = self._settle_and_rebuild(what, pub, settles.pop(0), make)
                    continue
                errors = ""
                try:
                    errors = str(robot.state.last_motion_errors)
                except Exception:
                    pass
                try:
                    self._recover(what)
                    tail = "errors recovered, arm holds"
                except DriverError as rec:
                    tail = str(rec)
                raise DriverError(f"{what}: motion aborted by the robot: {exc} {errors}; {tail}".replace("  ", " ")) from exc
            pub.feed(self._drain())
            if not overran:
                return
            self._end_motion()
            if not (settles and make is not None):
                raise DriverError(f"{what}: the motion did not finish within {limit_s:g} s (arm stopped); is the "
                                  "robot in FCI mode and not held by its brakes or the user stop?")
            # franky-sim on a starved machine once left a 3 s tap running for good: stop, retry
            motion = self._settle_and_rebuild(what, pub, settles.pop(0), make)

    def _settle_and_rebuild(self, what: str, pub: _Publisher, settle_s: float, make: Callable[[], Any]) -> Any:
        """Before a retry: clear errors, hold ``settle_s`` while publishing and then until the arm
        is at rest (at most :data:`REST_WAIT_S` more), build a fresh motion."""
        robot = self._robot
        if robot.has_errors:
            self._recover(what)
        self._idle(pub, settle_s)
        self._idle(pub, REST_WAIT_S,
                   until=lambda state: float(np.max(np.abs(np.asarray(state.dq, np.float64)))) < REST_DQ_RAD_S)
        return make()

    def _end_motion(self) -> None:
        """Stop the motion in progress and wait (up to 2 s) until franky has ended it."""
        robot = self._robot
        self._watchdog.beat("Robot.stop")
        try:
            robot.stop()
        except Exception:
            pass
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            self._watchdog.beat("Robot.join_motion")
            try:
                if robot.join_motion(0.01):
                    return
            except Exception:
                return  # a stopped motion may end with an exception: it has ended

    def _idle(self, pub: _Publisher, duration_s: float, until: Callable[[Any], bool] | None = None) -> bool:
        """Publish the robot state while nothing moves the arm, until ``until(state)`` holds for
        the state just published (True) or for ``duration_s`` (False when ``until`` was given and
        did not hold by then). Each loop reads ``robot.state`` once."""
        robot = self._robot
        deadline = time.monotonic() + duration_s
        while True:
            self._ctrl_c.check()
            self._watchdog.beat("Robot.state")
            state = robot.state
            pub.feed([state])
            if until is not None and until(state):
                return True
            if time.monotonic() >= deadline:
                return until is None
            time.sleep(0.002)

    def _squeeze(self, what: str, step: Squeeze, pub: _Publisher) -> None:
        g = self._gripper
        if g is None:
            raise DriverError(f"{what}: needs a gripper (driver config has \"gripper\": false)")
        self._watchdog.beat("Gripper.width")
        width0 = float(g.width)
        target = max(0.0, width0 - step.depth_m)
        for k in range(step.cycles):
            t0 = time.monotonic()
            for attempt in (1, 2):
                fut = g.grasp_async(target, step.speed_m_s, step.force_n, epsilon_inner=step.depth_m + 0.01,
                                    epsilon_outer=0.01)
                self._await_hand(pub, fut, what, f"squeeze {k + 1}", step.depth_m, step.speed_m_s)
                try:
                    ok, problem = bool(fut.get()), ""
                except Exception as exc:
                    ok, problem = False, str(exc)
                if ok:
                    break
                if attempt == 1:
                    # a grasp reported outside its window is commanded once more (harmless: the same
                    # close again); franky-sim on a starved machine declares a close settled early
                    continue
                raise DriverError(
                    f"{what}: squeeze {k + 1}: grasp to {target * 1000:.1f} mm with {step.force_n} N failed twice "
                    f"({problem or 'outside its window'}; width now {float(g.width) * 1000:.1f} mm): "
                    "is the object still held?"
                )
            fut = g.move_async(width0, step.speed_m_s)
            self._await_hand(pub, fut, what, f"release after squeeze {k + 1}", step.depth_m, step.speed_m_s)
            rest = step.cycle_s - (time.monotonic() - t0)
            if rest > 0:
                self._idle(pub, rest)
