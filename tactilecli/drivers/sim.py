"""The simulated driver: a Franka-like arm holding a world object, and its fingertip microphones.

:class:`SimRobot` turns each procedure into an end-effector trajectory at 1 kHz (minimum-jerk
moves between stations, the EPs as the paper describes them), runs the world's sensor model
(:class:`tactilecli.world.sensors.SensorModel`) on it and publishes joint states, wrench and
velocity at 100 Hz on a virtual clock. :class:`SimMicrophone` hands out the audio of the same
model in 1024-sample blocks as the virtual clock passes them. Nothing here is visible to the
capture session: it sees a Robot and a Microphone.

Joint states come from a linearisation of the FR3/Panda kinematics (standard DH) about a
reference pose over the table: q = q_ref + J^+ [dp; dtheta]. They are plausible and smooth, not
an exact inverse kinematics (the dataset does not use them; the franky driver publishes real ones).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from tactilecli.drivers.base import AudioBlock, Procedure, StateSink
from tactilecli.errors import DriverError, SafetyError
from tactilecli.labels import TRANSIT
from tactilecli.world.catalogue import Placement
from tactilecli.world.objects import ObjectSpec
from tactilecli.world.sensors import MOTION_RATE, Motion, SensorModel, SensorOutput

__all__ = ["SimMicrophone", "SimRobot", "make_sim_driver"]

EPOCH_NS = 1_700_000_000_000_000_000  # the virtual clock starts here (deterministic files)
BLOCK = 1024
JOINTS = tuple(f"fr3_joint{i}" for i in range(1, 8)) + ("fr3_finger_joint1",)
CERAMIC_XY = (0.40, 0.30)
CERAMIC_Z = 0.012
OPEN_MARGIN_M = 0.03
HOLD_CLOSURE_M = 1.5e-3
MAX_WIDTH_M = 0.08
Q_REF = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785])
# Swing and shake are arcs about a pivot on the tool axis above the TCP (docs/world.md): the swing
# about the wrist (joint 6 sits ~0.2 m above a Franka Hand's TCP), the shake a shorter, faster arc.
SWING_PIVOT_M = 0.20
SHAKE_PIVOT_M = 0.08
# per-repetition variation (log-normal sigma of amplitude and period) and the squeeze depth's
# per-trial scale on the schedule's nominal closure
REP_AMP_SIGMA = 0.06
REP_PERIOD_SIGMA = 0.04
SQUEEZE_SCALE = (0.75, 1.25)


def _repetitions(n: int, reps: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Phase in repetitions (0 .. reps over n samples) and an amplitude factor per sample: each
    repetition gets its own period and amplitude, blended linearly between repetition centres
    (the phase stays smooth); the amplitude factor is 1 at both ends."""
    reps = max(int(reps), 1)
    amp_k = np.exp(rng.normal(0.0, REP_AMP_SIGMA, reps))
    rate_k = np.exp(-rng.normal(0.0, REP_PERIOD_SIGMA, reps))
    u = np.arange(n) / max(n - 1, 1) * reps
    kidx = np.clip(u - 0.5, 0.0, reps - 1)
    rate = np.interp(kidx, np.arange(reps), rate_k)
    phase = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]))])
    phase *= reps / max(phase[-1], 1e-12)
    window = np.sin(np.pi * np.arange(n) / max(n - 1, 1)) ** 2
    amp = 1.0 + (np.interp(kidx, np.arange(reps), amp_k) - 1.0) * window
    return phase, amp

# Panda/FR3 modified DH: a, d, alpha per joint, then flange and hand (TCP 0.1034 m past the flange)
_DH = ((0.0, 0.333, 0.0), (0.0, 0.0, -math.pi / 2), (0.0, 0.316, math.pi / 2), (0.0825, 0.0, math.pi / 2),
       (-0.0825, 0.384, -math.pi / 2), (0.0, 0.0, math.pi / 2), (0.088, 0.0, math.pi / 2))


def _fk(q: np.ndarray) -> np.ndarray:
    """TCP pose (4x4) of joint angles q [7] (rad)."""
    T = np.eye(4)
    for (a, d, al), th in zip(_DH, q):
        ca, sa, ct, st = math.cos(al), math.sin(al), math.cos(th), math.sin(th)
        T = T @ np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -d * sa], [st * sa, ct * sa, ca, d * ca],
                          [0, 0, 0, 1]])
    flange = np.eye(4)
    flange[2, 3] = 0.107 + 0.1034
    c = math.cos(-math.pi / 4)
    s = math.sin(-math.pi / 4)
    flange[:2, :2] = [[c, -s], [s, c]]
    return T @ flange


def _jacobian(q: np.ndarray) -> np.ndarray:
    """Geometric Jacobian [6, 7] by central differences of the forward kinematics."""
    J = np.zeros((6, 7))
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = 1e-6
        A, B = _fk(q + dq), _fk(q - dq)
        J[:3, i] = (A[:3, 3] - B[:3, 3]) / 2e-6
        dR = A[:3, :3] @ B[:3, :3].T
        J[3:, i] = Rotation.from_matrix(dR).as_rotvec() / 2e-6
    return J


def _minjerk(n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n) if n > 1 else np.ones(1)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _axis_rot(axis: int, theta: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros((theta.size, 3, 3))
    i, j = [(1, 2), (0, 2), (0, 1)][axis]
    R[:, axis, axis] = 1.0
    R[:, i, i], R[:, j, j] = c, c
    R[:, i, j], R[:, j, i] = -s, s
    if axis == 1:
        R[:, i, j], R[:, j, i] = s, -s
    return R


@dataclass
class _Pose:
    p: np.ndarray
    R: np.ndarray
    width: float


class _World:
    """What the simulated robot and microphone share: the sensor model, the clock, pending audio."""

    def __init__(self, obj: ObjectSpec, placement: Placement, seed: int, n_mics: int, sample_rate: int) -> None:
        self.obj, self.placement = obj, placement
        self.model = SensorModel(obj, n_mics=n_mics, sample_rate=sample_rate, seed=seed,
                                 grasp_depth_m=placement.grasp_depth_m, mic_phase_rad=placement.mic_phase_rad,
                                 table_xy=(placement.table_x_m, placement.table_y_m))
        self.clock_ns = EPOCH_NS
        self.sample_rate = sample_rate
        self.n_mics = n_mics
        self.audio_parts: list[np.ndarray] = []
        self.audio_pending = np.zeros((0, n_mics), np.int16)
        self.audio_next = 0  # global index of the first pending sample
        self.audio_t0: int | None = None
        # per-repetition variation of the EP motions and the trial's squeeze depth
        self.motion_rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x307]))
        self.squeeze_scale = float(self.motion_rng.uniform(*SQUEEZE_SCALE))


class SimRobot:
    """A simulated arm holding ``obj`` at ``placement``; publishes at 100 Hz on a virtual clock."""

    name = "sim"

    def __init__(self, world: _World, *, max_speed_m_s: float = 1.0, pace: float | None = None) -> None:
        self._w = world
        self._connected = False
        self._stopped = False
        self.max_speed_m_s = max_speed_m_s
        # at most `pace` x real time (None: as fast as the model runs); the virtual clock is kept,
        # only the publishing waits, so a paced recording is byte-identical to an unpaced one
        self.pace = pace
        self._pace_origin: tuple[float, int] | None = None
        obj, pl = world.obj, world.placement
        self._tcp_above_bottom = obj.height_m - min(pl.grasp_depth_m, 0.5 * obj.height_m)
        R0 = np.diag([1.0, -1.0, -1.0])  # gripper pointing down
        p0 = np.array([pl.table_x_m, pl.table_y_m, self._tcp_above_bottom + 0.15])
        self._pose = _Pose(p0, R0, min(2 * obj.radius_m + OPEN_MARGIN_M, MAX_WIDTH_M + OPEN_MARGIN_M))
        self._q_ref = Q_REF
        self._p_ref = _fk(Q_REF)[:3, 3]
        self._R_ref = _fk(Q_REF)[:3, :3]
        self._Jpinv = np.linalg.pinv(_jacobian(Q_REF))

    # -- protocol ------------------------------------------------------------------------------
    def connect(self) -> None:
        if 2 * self._w.obj.radius_m > MAX_WIDTH_M:
            raise DriverError(f"sim: object {self._w.obj.object_id} is {2 * self._w.obj.radius_m:.3f} m wide; "
                              f"the gripper opens to {MAX_WIDTH_M} m")
        self._connected = True

    def clock_ns(self) -> int:
        return self._w.clock_ns

    def check(self, procedure: Procedure) -> None:
        d = float(procedure.params.get("duration_s", 0.0))
        if not (0.0 < d <= 600.0):
            raise SafetyError(f"procedure {procedure.index} ({procedure.ep}): duration_s={d}; expected 0 < d <= 600 s")
        amp = float(procedure.params.get("amplitude_deg", 0.0))
        if amp > 60.0:
            raise SafetyError(f"procedure {procedure.index} ({procedure.ep}): amplitude_deg={amp}; limit is 60 deg")

    def execute(self, procedure: Procedure, sink: StateSink) -> None:
        if not self._connected:
            raise DriverError("sim: execute() before connect()")
        motion = self._plan(procedure)
        ep = procedure.ep if procedure.ep != TRANSIT else "transit"
        out = self._w.model.step(motion, ep)
        w = self._w
        if w.audio_t0 is None:
            w.audio_t0 = out.audio_t0_ns
        w.audio_pending = np.concatenate([w.audio_pending, out.audio]) if w.audio_pending.size else out.audio
        # joint states from the linearised kinematics, at the published instants
        pick = ((out.stamps_ns - motion.t0_ns) // 1_000_000).astype(np.int64)
        p, R, width = motion.position[pick], motion.rotation[pick], motion.gripper_width[pick]
        dth = Rotation.from_matrix(np.einsum("nij,kj->nik", R, self._R_ref)).as_rotvec()
        q = self._q_ref[None, :] + (np.c_[p - self._p_ref, dth] @ self._Jpinv.T)
        # measured joint velocities: the twist is O_dP_EE = J dq of these (J J^+ = I)
        qd = out.velocity @ self._Jpinv.T
        effort = -(out.wrench @ np.linalg.pinv(self._Jpinv))  # tau = J^T F with J ~ pinv(J^+)
        names = JOINTS
        # the Franka Hand reports its width only (franka_gripper: position = width / 2 per finger,
        # velocity and effort 0): no finger force
        pos_a, vel_a = np.c_[q, width / 2], np.c_[qd, np.zeros(len(pick))]
        eff_a = np.c_[effort, np.zeros(len(pick))]
        # a capture session's sink packs the whole stretch at once (same bytes); others get calls
        series = getattr(sink, "series", None)
        step = series(out.stamps_ns, names, pos_a, vel_a, eff_a, out.wrench, out.wrench_k,
                      out.velocity) if series is not None else None
        if step is None:
            step = self._calls(sink, names, pos_a, vel_a, eff_a, out)
        for k, t in enumerate(out.stamps_ns.tolist()):
            if self._stopped:
                raise KeyboardInterrupt
            if self.pace is not None:
                self._wait_for(t)
            w.clock_ns = t
            step(k)
        w.clock_ns = motion.t0_ns + motion.n * 1_000_000
        self._pose = _Pose(motion.position[-1].copy(), motion.rotation[-1].copy(), float(motion.gripper_width[-1]))

    @staticmethod
    def _calls(sink: StateSink, names: tuple[str, ...], pos_a: np.ndarray, vel_a: np.ndarray, eff_a: np.ndarray,
               out: SensorOutput) -> Callable[[int], None]:
        """Publish stamp k through the sink's per-message calls (any StateSink)."""
        pos, vel, eff = pos_a.tolist(), vel_a.tolist(), eff_a.tolist()
        wr, wk, tw = out.wrench.tolist(), out.wrench_k.tolist(), out.velocity.tolist()
        stamps = out.stamps_ns.tolist()
        wrench_k = getattr(sink, "wrench_k", None)  # sinks without it get the base frame only

        def step(k: int) -> None:
            t, f, v = stamps[k], wr[k], tw[k]
            sink.joint_state(t, names, pos[k], vel[k], eff[k])
            sink.wrench(t, f[:3], f[3:])
            if wrench_k is not None:
                fk = wk[k]
                wrench_k(t, fk[:3], fk[3:])
            sink.twist(t, v[:3], v[3:])

        return step

    def stop(self) -> None:
        self._stopped = True

    def close(self) -> None:
        self._connected = False

    def _wait_for(self, t_ns: int) -> None:
        """Sleep until virtual time ``t_ns`` is due at ``pace`` x real time."""
        now = time.monotonic()
        if self._pace_origin is None:
            self._pace_origin = (now, t_ns)
            return
        wall0, virt0 = self._pace_origin
        ahead = (t_ns - virt0) / 1e9 / float(self.pace) - (now - wall0)  # type: ignore[arg-type]  # called only when pace is set
        if ahead > 0:
            time.sleep(ahead)

    def facts(self) -> Mapping[str, str]:
        return {"driver": "sim", "robot": "simulated FR3 (tactilecli world)", "motion_rate_hz": str(MOTION_RATE)}

    # -- trajectories ----------------------------------------------------------------------------
    def _station(self, name: str) -> tuple[float, float, float]:
        if name == "ceramic":
            return (*CERAMIC_XY, CERAMIC_Z)
        return (self._w.placement.table_x_m, self._w.placement.table_y_m, 0.0)

    def _plan(self, proc: Procedure) -> Motion:
        prm = proc.params
        n = max(int(round(float(prm["duration_s"]) * MOTION_RATE)), 1)
        t = np.arange(n) / MOTION_RATE
        cur = self._pose
        p = np.repeat(cur.p[None, :], n, axis=0)
        R = np.repeat(cur.R[None, :, :], n, axis=0)
        width = np.full(n, cur.width)
        obj = self._w.obj
        w_rng = self._w.motion_rng
        hold = 2 * obj.radius_m - HOLD_CLOSURE_M
        open_w = min(2 * obj.radius_m + OPEN_MARGIN_M, MAX_WIDTH_M + OPEN_MARGIN_M)
        ep = proc.ep
        if ep == TRANSIT:
            motion = str(prm.get("motion", "pause"))
            sx, sy, sz = self._station(str(prm.get("to", "table")))
            target = np.array([sx, sy, sz + float(prm.get("height_m", 0.0)) + self._tcp_above_bottom])
            if motion == "approach":
                start = target + np.array([0.0, 0.0, 0.15])
                p = start + _minjerk(n)[:, None] * (target - start)
                width[:] = open_w
            elif motion == "grasp":
                s = _minjerk(max(int(0.6 * n), 1))
                width[: s.size] = cur.width + s * (hold - cur.width)
                width[s.size:] = hold
            elif motion == "release":
                s = _minjerk(max(int(0.6 * n), 1))
                width[: s.size] = cur.width + s * (open_w - cur.width)
                width[s.size:] = open_w
            elif motion == "retreat":
                p = cur.p + _minjerk(n)[:, None] * np.array([0.0, 0.0, 0.15])
            elif motion == "move":
                p = cur.p + _minjerk(n)[:, None] * (target - cur.p)
            # "pause": hold still
        elif ep in ("swing", "shake"):
            amp = math.radians(float(prm["amplitude_deg"]))
            period = float(prm["period_s"])
            phase, scale = _repetitions(n, int(prm.get("repetitions", round(t[-1] / period) or 1)), w_rng)
            ramp = np.clip(np.minimum(t, t[-1] - t) / (0.25 * period), 0.0, 1.0)
            theta = amp * scale * np.sin(2 * np.pi * phase) * (0.5 - 0.5 * np.cos(np.pi * ramp))
            R = np.einsum("ij,njk->nik", cur.R, _axis_rot(0 if ep == "swing" else 1, theta))
            # an arc: the tool turns about a pivot on its axis above the TCP, so the TCP translates
            lever = SWING_PIVOT_M if ep == "swing" else SHAKE_PIVOT_M
            pivot = cur.p - lever * cur.R[:, 2]
            p = pivot[None, :] + lever * R[:, :, 2]
        elif ep in ("tap_table", "tap_cavity"):
            lift = float(prm["lift_m"])
            phase, scale = _repetitions(n, int(prm["repetitions"]), w_rng)
            surface_tcp = cur.p[2] - lift
            p[:, 2] = surface_tcp + lift * scale * np.abs(np.cos(np.pi * phase))
        elif ep == "squeeze":
            phase, scale = _repetitions(n, int(prm["repetitions"]), w_rng)
            prof = np.interp(phase % 1.0, [0.0, 0.3, 0.6, 0.9, 1.0], [0.0, 1.0, 1.0, 0.0, 0.0])
            prof = 0.5 - 0.5 * np.cos(np.pi * prof)
            width = hold - float(prm["squeeze_m"]) * self._w.squeeze_scale * scale * prof
        elif ep == "slide":
            dist = float(prm["slide_m"])
            phase, scale = _repetitions(n, int(prm["repetitions"]), w_rng)
            p[:, 1] = cur.p[1] + dist * scale * (0.5 - 0.5 * np.cos(2 * np.pi * phase))
        else:
            raise DriverError(f"sim: procedure {proc.index} has unknown ep {ep!r}")
        speed = np.linalg.norm(np.diff(p, axis=0), axis=1).max(initial=0.0) * MOTION_RATE
        if speed > self.max_speed_m_s:
            raise SafetyError(f"procedure {proc.index} ({ep}): peak speed {speed:.2f} m/s over the "
                              f"{self.max_speed_m_s} m/s limit")
        return Motion(self._w.clock_ns, p, R, width)


class SimMicrophone:
    """The fingertip microphones of the simulated hand: blocks appear as the virtual clock passes."""

    def __init__(self, world: _World) -> None:
        self._w = world
        self.sample_rate = world.sample_rate
        self.channels = world.n_mics
        self._started = False
        self._due_ns: int | None = None  # when the next whole block ends (None: to be computed)

    def start(self, clock_ns: int) -> None:
        self._started = True

    def _t(self, index: int) -> int:
        assert self._w.audio_t0 is not None
        return self._w.audio_t0 + (index * 1_000_000_000) // self.sample_rate

    def read(self, until_ns: int | None = None) -> list[AudioBlock]:
        w = self._w
        if not self._started or w.audio_t0 is None:
            return []
        limit = w.clock_ns if until_ns is None else min(until_ns, w.clock_ns)
        if self._due_ns is None:
            self._due_ns = self._t(w.audio_next + BLOCK)
        if limit < self._due_ns:  # the session drains at every stamp: most calls end here
            return []
        out: list[AudioBlock] = []
        taken = 0
        avail = w.audio_pending.shape[0]
        while avail - taken >= BLOCK and self._t(w.audio_next + taken + BLOCK) <= limit:
            out.append(AudioBlock(self._t(w.audio_next + taken), w.audio_pending[taken:taken + BLOCK]))
            taken += BLOCK
        if taken:
            w.audio_pending = w.audio_pending[taken:]
            w.audio_next += taken
            self._due_ns = None
        return out

    def stop(self) -> list[AudioBlock]:
        w = self._w
        blocks = self.read(until_ns=None)
        if w.audio_pending.shape[0] and w.audio_t0 is not None:
            while w.audio_pending.shape[0]:
                k = min(BLOCK, w.audio_pending.shape[0])
                blocks.append(AudioBlock(self._t(w.audio_next), w.audio_pending[:k]))
                w.audio_pending = w.audio_pending[k:]
                w.audio_next += k
        self._due_ns = None
        self._started = False
        return blocks

    def facts(self) -> Mapping[str, str]:
        return {"microphone": f"simulated contact microphones x{self.channels}",
                "sample_rate": str(self.sample_rate), "clock_offset_ns": "0"}


def make_sim_driver(obj: ObjectSpec, *, seed: int = 0, placement: Placement | None = None, n_mics: int = 2,
                    sample_rate: int = 44100, pace: float | None = None) -> tuple[SimRobot, SimMicrophone]:
    """A simulated robot and microphone pair sharing one world (object, placement, seed).

    ``pace``: publish at most this many times real time (1.0 is a live robot's pace, for trying
    `listen` or a live decoder against the simulator); None runs as fast as the model does.
    """
    if n_mics < 1 or n_mics > 8:
        raise DriverError(f"sim: n_mics={n_mics}; expected 1..8")
    if pace is not None and not (math.isfinite(pace) and pace > 0):
        raise DriverError(f"sim: pace={pace}; expected a positive number (times real time)")
    pl = placement or Placement("default", 0.5, 0.0, 0.025, 0.3)
    world = _World(obj, pl, seed, n_mics, sample_rate)
    return SimRobot(world, pace=pace), SimMicrophone(world)
