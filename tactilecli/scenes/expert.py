"""The scripted expert: the right strategy from the hidden properties, motion by MuJoCo-side IK.

Each motion is a Cartesian segment of the tool centre point with a minimum-jerk time profile
and a slerp of orientation, turned into 15 Hz joint targets by damped-least-squares IK
(warm-started from the previous step). The expert reacts to the simulation where a person
teleoperating would (it keeps tilting while liquid still flows, up to a time limit).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np

from tactilecli.scenes.build import BOX_SIZE, DONE_Q, HOME_Q
from tactilecli.scenes.layout import PLACE_OFFSETS, PLACES, SINK, region_of
from tactilecli.scenes.sim import CONTROL_HZ, MAX_WIDTH, SceneSim

__all__ = ["SIDE_SEEDS", "SIDE_Q", "Expert", "ExpertConfig", "rot_side", "rot_top"]

#: Postures with the hand horizontal near the table (seeds for side-grasp IK; q1 is turned
#: towards the goal) (rad).
SIDE_Q = (0.0, 0.67, 0.36, -2.86, 2.6, 1.31, -2.68)
SIDE_SEEDS = (SIDE_Q, (0.0, 1.5, -0.94, -2.3, -2.2, 2.2, -1.14), (0.0, 0.5, 0.0, -2.4, 0.0, 4.2, 0.78))


#: the most a transit step moves the IK seed towards the blended posture (rad): the seed stays
#: next to the previous step's solution, so the path keeps to one IK branch where it can (home to
#: a side-grasp posture still switches branch once, a 0.75 rad step with the TCP on the line)
TRANSIT_STEP_RAD = 0.1

#: Side posture families by approach class (see Expert.rest_posture); the arm is the same in every scene.
_REFERENCE_REST: dict[int, np.ndarray] = {}


def rot_top(phi: float) -> np.ndarray:
    """TCP orientation pointing down, fingers closing tangentially to the radial angle ``phi``."""
    x = np.array([np.cos(phi), np.sin(phi), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    return np.column_stack([x, np.cross(z, x), z])


def rot_side(phi: float, pitch: float = 0.3) -> np.ndarray:
    """TCP orientation approaching along ``phi``, ``pitch`` rad below the horizontal, fingers
    closing tangentially (horizontal)."""
    z = np.array([np.cos(phi) * np.cos(pitch), np.sin(phi) * np.cos(pitch), -np.sin(pitch)])
    y = np.array([np.sin(phi), -np.cos(phi), 0.0])
    return np.column_stack([np.cross(y, z), y, z])  # x up: the hand tilted from "down" about its y axis


def rot_side_dir(direction: np.ndarray, pitch: float = 0.3) -> np.ndarray:
    """Side-grasp orientation approaching along the horizontal ``direction`` (2,)."""
    d = np.asarray(direction, dtype=float)[:2]
    d = d / np.linalg.norm(d)
    return rot_side(float(np.arctan2(d[1], d[0])), pitch)


def rot_about_z(rot: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return rot @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _slerp(r0: np.ndarray, r1: np.ndarray, s: float) -> np.ndarray:
    q0, q1 = np.zeros(4), np.zeros(4)
    mujoco.mju_mat2Quat(q0, r0.reshape(-1))
    mujoco.mju_mat2Quat(q1, r1.reshape(-1))
    if np.dot(q0, q1) < 0:
        q1 = -q1
    dot = float(np.clip(np.dot(q0, q1), -1.0, 1.0))
    if dot > 0.9995:
        q = q0 + s * (q1 - q0)
    else:
        th = np.arccos(dot)
        q = (np.sin((1 - s) * th) * q0 + np.sin(s * th) * q1) / np.sin(th)
    q /= np.linalg.norm(q)
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, q)
    return out.reshape(3, 3)


@dataclass(frozen=True)
class ExpertConfig:
    """Speeds and margins of the scripted expert (SI units)."""

    speed_m_s: float = 0.25          # average Cartesian speed of free moves
    approach_m: float = 0.10         # pre-grasp stand-off
    lift_z_m: float = 0.40           # carry height of the TCP (carried objects clear standing ones)
    squeeze_m: float = 0.012         # commanded width below the object's width
    open_margin_m: float = 0.025     # opened width above the object's width
    pour_angle_rad: float = 2.1      # wrist roll while pouring (~120 degrees)
    pour_max_s: float = 5.0          # give up tilting after this long
    #: after a pour the container rises this much (m), still tilted, and tilts back up there: an
    #: upright container over the sink then looks different before the pour (tilt next) and after
    #: it (carry on), and a tilting-back container differs from a tilting-down one at the same
    #: angle; a policy that sees only the present state could tell neither pair apart otherwise
    pour_lift_m: float = 0.08
    settle_steps: int = 6            # steps to wait after closing / opening
    #: steps held still at the grasp pose before the gripper closes (0.33 s at 15 Hz): the arm's
    #: position controller settles there, as a demonstrator waits for it to, and the close then
    #: follows an observable state (the hand stopped at the object) instead of a time on the clock
    grasp_dwell_steps: int = 5


class Expert:
    """Generates 15 Hz actions (8,) for one object and one strategy against a live :class:`SceneSim`."""

    def __init__(self, sim: SceneSim, config: ExpertConfig | None = None) -> None:
        self.sim = sim
        self.cfg = config or ExpertConfig()
        self._scratch = mujoco.MjData(sim.model)
        self.q = np.asarray(sim.target[:7], dtype=float).copy()
        self.width = float(sim.target[7])
        self.ik_error_m = 0.0

    # ------------------------------------------------------------------ primitives

    def _action(self) -> np.ndarray:
        return np.concatenate([self.q, [self.width]])

    def move(self, pos: np.ndarray, rot: np.ndarray, *, duration_s: float | None = None) -> Iterator[np.ndarray]:
        """A short move: the goal solved by continuation from the current posture (same posture
        family), reached by a minimum-jerk joint interpolation (close to a straight line for the
        short approach, lift and descent moves it is used for). Falls back to per-step
        Cartesian IK where the continuation does not reach the goal."""
        p0, r0 = self._fk(self.q)
        dist = float(np.linalg.norm(pos - p0))
        if duration_s is None:
            duration_s = max(0.6, dist / self.cfg.speed_m_s)
        q1, err = self.sim.solve_ik(pos, rot, self.q, scratch=self._scratch, iters=200, rest=self.q)
        if err < 2e-3:
            yield from self.move_to_q(q1, duration_s=max(duration_s, float(np.max(np.abs(q1 - self.q))) / 1.2))
            return
        n = max(1, int(round(duration_s * CONTROL_HZ)))
        for k in range(1, n + 1):
            s = k / n
            s = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum jerk
            p = p0 + s * (pos - p0)
            r = _slerp(r0, rot, s)
            self.q, err = self.sim.solve_ik(p, r, self.q, scratch=self._scratch, iters=40, rest=self.q)
            self.ik_error_m = max(self.ik_error_m, err)
            yield self._action()

    def rest_posture(self, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """The fixed rest posture of the goal's posture family, turned towards the goal (q1 +
        the goal's azimuth): HOME_Q for a hand pointing down; for a horizontal hand, the
        posture with the most joint-limit margin at a reference goal (0.52 m ahead, 8 cm up) with
        the same approach relative to the goal's azimuth (radial, either tangent, inward),
        computed once. It is both the IK seed and the null-space target, so nearby goals get
        nearby postures: one posture family per strategy, which a policy can average."""
        lo, hi = self.sim.jnt_range[:, 0], self.sim.jnt_range[:, 1]
        phi = float(np.arctan2(pos[1], pos[0]))
        if rot[2, 2] < -0.5:
            rest = np.asarray(HOME_Q, dtype=float).copy()
        else:
            psi = float(np.arctan2(rot[1, 2], rot[0, 2]))
            cls = int(np.round(((psi - phi + np.pi) % (2 * np.pi) - np.pi) / (np.pi / 2))) % 4
            rest = self._reference_rest(cls).copy()
        rest[0] = float(np.clip(rest[0] + phi, lo[0], hi[0]))
        return rest

    def _reference_rest(self, cls: int) -> np.ndarray:
        """Side posture family ``cls`` (approach turned cls x 90 degrees from radial), at azimuth 0."""
        if cls in _REFERENCE_REST:
            return _REFERENCE_REST[cls]
        lo, hi = self.sim.jnt_range[:, 0], self.sim.jnt_range[:, 1]
        pos = np.array([0.52, 0.0, 0.08])
        rot = rot_side(cls * np.pi / 2)
        seeds = [np.asarray(b, dtype=float) for b in (SIDE_Q, *SIDE_SEEDS[1:])]
        seeds += list(np.random.default_rng(1234).uniform(lo * 0.9, hi * 0.9, size=(16, 7)))
        best, best_key = seeds[0], (np.inf, 0.0)
        for seed in seeds:
            q, err = self.sim.solve_ik(pos, rot, seed, scratch=self._scratch, iters=150, rest=seed)
            margin = float(np.min(np.minimum(q - lo, hi - q) / (hi - lo)))
            key = (max(err, 1e-3), -margin)
            if key < best_key:
                best, best_key = q, key
        _REFERENCE_REST[cls] = best
        return best

    def solve(self, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """IK at a free-move goal from the family's fixed rest posture (seed and null-space
        target, :meth:`rest_posture`); only if that misses the goal (> 1 mm), from the current
        posture with the same null-space target, then the other side seeds."""
        rest = self.rest_posture(pos, rot)
        best, err = self.sim.solve_ik(pos, rot, rest, scratch=self._scratch, iters=200, rest=rest)
        if err > 1e-3:
            lo, hi = self.sim.jnt_range[:, 0], self.sim.jnt_range[:, 1]
            seeds = [self.q.copy()]
            for base in SIDE_SEEDS[1:]:
                seed = np.asarray(base, dtype=float).copy()
                seed[0] = float(np.clip(seed[0] + np.arctan2(pos[1], pos[0]), lo[0], hi[0]))
                seeds.append(seed)
            for seed in seeds:
                q, e = self.sim.solve_ik(pos, rot, seed, scratch=self._scratch, iters=200, rest=rest)
                if e < err:
                    best, err = q, e
                if err <= 1e-3:
                    break
        self.ik_error_m = max(self.ik_error_m, err if err > 1e-3 else 0.0)
        return best

    def move_joint(self, pos: np.ndarray, rot: np.ndarray, *, duration_s: float | None = None,
                   q_goal: np.ndarray | None = None) -> Iterator[np.ndarray]:
        """A free move: IK at the goal (or ``q_goal``), then a minimum-jerk interpolation in joint space."""
        q1 = self.solve(pos, rot) if q_goal is None else np.asarray(q_goal, dtype=float)
        q0 = self.q.copy()
        if duration_s is None:
            p0, _ = self._fk(q0)
            duration_s = max(0.8, float(np.linalg.norm(pos - p0)) / self.cfg.speed_m_s,
                             float(np.max(np.abs(q1 - q0))) / 1.2)
        n = max(1, int(round(duration_s * CONTROL_HZ)))
        for k in range(1, n + 1):
            s = k / n
            s = 10 * s**3 - 15 * s**4 + 6 * s**5
            self.q = q0 + s * (q1 - q0)
            yield self._action()

    def carry(self, pos: np.ndarray, rot: np.ndarray, *, duration_s: float | None = None) -> Iterator[np.ndarray]:
        """A move that tracks the TCP pose at every step (per-step IK): what a held container's
        orientation must follow (a joint-space move may tilt it on the way)."""
        p0, r0 = self._fk(self.q)
        if duration_s is None:
            duration_s = max(0.8, float(np.linalg.norm(pos - p0)) / self.cfg.speed_m_s)
        n = max(1, int(round(duration_s * CONTROL_HZ)))
        for k in range(1, n + 1):
            s = k / n
            s = 10 * s**3 - 15 * s**4 + 6 * s**5
            self.q, err = self.sim.solve_ik(p0 + s * (pos - p0), _slerp(r0, rot, s), self.q, scratch=self._scratch,
                                            iters=60, rest=self.q)
            self.ik_error_m = max(self.ik_error_m, err)
            yield self._action()

    def move_to_q(self, q1: np.ndarray, *, duration_s: float | None = None) -> Iterator[np.ndarray]:
        """Minimum-jerk joint-space move to ``q1`` (7,) rad."""
        q0 = self.q.copy()
        if duration_s is None:
            duration_s = max(0.8, float(np.max(np.abs(q1 - q0))) / 1.2)
        n = max(1, int(round(duration_s * CONTROL_HZ)))
        for k in range(1, n + 1):
            s = k / n
            self.q = q0 + (10 * s**3 - 15 * s**4 + 6 * s**5) * (q1 - q0)
            yield self._action()

    def transit(self, q1: np.ndarray, *, duration_s: float | None = None) -> Iterator[np.ndarray]:
        """A free move into posture ``q1`` (7,) along the straight line between the two TCP poses.

        Each step solves IK for the line's pose (orientation slerped) with the posture blended
        between the start and ``q1`` as null-space target, seeded at most ``TRANSIT_STEP_RAD``
        from the previous solution towards it, so the hand stays on the line and arrives in
        ``q1``'s family. A plain joint-space interpolation between postures of
        different families swings the hand far off that line: from ``HOME_Q`` to a side-grasp
        posture at carry height (0.40 m) it dipped to 0.16 m, through a 14.5 cm container
        standing beside the goal."""
        q0 = self.q.copy()
        q1 = np.asarray(q1, dtype=float)
        p0, r0 = self._fk(q0)
        p1, r1 = self._fk(q1)
        if duration_s is None:
            duration_s = max(0.8, float(np.linalg.norm(p1 - p0)) / self.cfg.speed_m_s, float(np.max(np.abs(q1 - q0))) / 1.2)
        n = max(1, int(round(duration_s * CONTROL_HZ)))
        for k in range(1, n):
            s = k / n
            s = 10 * s**3 - 15 * s**4 + 6 * s**5
            blend = q0 + s * (q1 - q0)
            seed = self.q + np.clip(blend - self.q, -TRANSIT_STEP_RAD, TRANSIT_STEP_RAD)
            self.q, err = self.sim.solve_ik(p0 + s * (p1 - p0), _slerp(r0, r1, s), seed, scratch=self._scratch,
                                            iters=60, rest=blend)
            self.ik_error_m = max(self.ik_error_m, err)
            yield self._action()
        self.q = q1.copy()
        yield self._action()

    def grip(self, width: float, steps: int | None = None) -> Iterator[np.ndarray]:
        self.width = float(np.clip(width, 0.0, MAX_WIDTH))
        for _ in range(steps if steps is not None else self.cfg.settle_steps):
            yield self._action()

    def home(self, goal: tuple[float, ...] = HOME_Q) -> Iterator[np.ndarray]:
        """Up, then along a straight line to the goal posture's TCP pose, then exactly into it."""
        p, r = self._fk(self.q)
        hp, hr = self._fk(np.asarray(goal, dtype=float))
        up = np.array([p[0], p[1], max(p[2], self.cfg.lift_z_m)])
        if up[2] - p[2] > 0.01:
            yield from self.move(up, r, duration_s=0.6)
        yield from self.move(hp, hr)
        q0, q1 = self.q.copy(), np.asarray(goal, dtype=float)
        n = max(8, int(round(float(np.max(np.abs(q1 - q0))) / 1.2 * CONTROL_HZ)))
        for k in range(1, n + 1):
            s = k / n
            self.q = q0 + (10 * s**3 - 15 * s**4 + 6 * s**5) * (q1 - q0)
            yield self._action()

    def park(self) -> Iterator[np.ndarray]:
        """Into the parked posture DONE_Q, where a finished segment idles (not HOME_Q, where it starts)."""
        yield from self.home(DONE_Q)

    def idle(self, steps: int) -> Iterator[np.ndarray]:
        for _ in range(steps):
            yield self._action()

    def _fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dd = self._scratch
        dd.qpos[:] = self.sim.data.qpos
        dd.qpos[self.sim._arm_q] = q
        mujoco.mj_kinematics(self.sim.model, dd)
        return dd.site_xpos[self.sim.tcp].copy(), dd.site_xmat[self.sim.tcp].reshape(3, 3).copy()

    # ------------------------------------------------------------------ skills

    def pick(self, i: int, grasp: str) -> Iterator[np.ndarray]:
        """Open, approach, close on object ``i`` with a ``top`` or ``side`` grasp, lift."""
        cfg, spec = self.cfg, self.sim.specs[i]
        pos, _ = self.sim.object_pose(i)
        width = 2 * spec.radius_m
        yield from self.grip(min(MAX_WIDTH, width + cfg.open_margin_m), 2)
        grasp_p, rot, q_pre = self.pregrasp(i, grasp)
        if grasp == "top":
            yield from self.move_joint(grasp_p + [0, 0, cfg.approach_m], rot, q_goal=q_pre)
            yield from self.move(grasp_p, rot, duration_s=0.8)
        else:
            q_low = q_pre
            back = -rot[:, 2] * cfg.approach_m
            back[2] = 0.0
            # Solve the low stand-off pose first (all seeds), carry that posture up to a point
            # high above it, turn the hand there in joint space, then go down and in along
            # straight lines in the same posture family.
            low = grasp_p + back
            high = np.array([low[0], low[1], cfg.lift_z_m])
            q_high, _ = self.sim.solve_ik(high, rot, q_low, scratch=self._scratch, iters=150, rest=q_low)
            yield from self.transit(q_high)
            yield from self.move_to_q(q_low, duration_s=1.0)
            yield from self.move(grasp_p, rot, duration_s=0.8)
        yield from self.idle(cfg.grasp_dwell_steps)
        yield from self.grip(width - cfg.squeeze_m)
        yield from self.move(grasp_p + [0, 0, 0.06], rot, duration_s=0.6)
        lift = np.array([grasp_p[0], grasp_p[1], max(cfg.lift_z_m, grasp_p[2] + 0.12)])
        yield from self.move(lift, rot, duration_s=0.8)

    def pregrasp(self, i: int, grasp: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Grasp point (3,), TCP orientation (3, 3) and the joint posture (7,) at the stand-off
        before the final approach of a ``top`` or ``side`` grasp of object ``i``."""
        cfg, spec = self.cfg, self.sim.specs[i]
        pos, _ = self.sim.object_pose(i)
        top_z = pos[2] + spec.height_m / 2
        if grasp == "top":
            rot = rot_top(float(np.arctan2(pos[1], pos[0])))
            grasp_p = np.array([pos[0], pos[1], top_z - min(0.02, spec.height_m * 0.3)])
            return grasp_p, rot, self.solve(grasp_p + [0, 0, cfg.approach_m], rot)
        z = float(np.clip(pos[2], 0.045, top_z - 0.025))
        grasp_p = np.array([pos[0], pos[1], z])
        rot, q_low = self._side_approach(i, grasp_p)
        return grasp_p, rot, q_low

    def _side_approach(self, i: int, grasp_p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Choose the side-approach direction with the most room for the hand (20 cm across
        the fingers) among tangential and radial approaches that the arm can reach."""
        phi = float(np.arctan2(grasp_p[1], grasp_p[0]))
        tangent = np.array([-np.sin(phi), np.cos(phi)])
        radial = np.array([np.cos(phi), np.sin(phi)])
        best: tuple[float, np.ndarray, np.ndarray] | None = None
        for d in (tangent, -tangent, radial):
            rot = rot_side_dir(d)
            back = -rot[:, 2] * self.cfg.approach_m
            back[2] = 0.0
            q_low = self.solve(grasp_p + back, rot)
            reach = float(np.linalg.norm(self._fk(q_low)[0] - (grasp_p + back)))
            room = self._room(i, grasp_p, d, rot[:, 1]) - (0.5 if reach > 3e-3 else 0.0)
            if best is None or room > best[0]:
                best = (room, rot, q_low)
        assert best is not None
        return best[1], best[2]

    def _room(self, i: int, grasp_p: np.ndarray, d: np.ndarray, across: np.ndarray) -> float:
        """Least horizontal distance between the hand's footprint along the approach and any
        other standing object or furniture wall (m)."""
        pts = []
        for shift in (0.0, self.cfg.approach_m):
            for behind in (0.04, 0.08, 0.12):
                for lateral in (-0.1, -0.05, 0.0, 0.05, 0.1):
                    pts.append(grasp_p[:2] - (shift + behind) * d + lateral * across[:2])
        pts_a = np.array(pts)
        room = np.inf
        for j in range(len(self.sim.specs)):
            if j == i:
                continue
            pj, _ = self.sim.object_pose(j)
            if region_of(pj[:2]) != "table":
                continue
            room = min(room, float(np.min(np.linalg.norm(pts_a - pj[:2], axis=1))) - self.sim.specs[j].radius_m)
        for region in (*PLACES.values(), SINK):
            if region.name not in self.sim.furniture_names:
                continue
            cx, cy = region.center
            hx, hy = region.half[0] + 0.012, region.half[1] + 0.012
            dx = np.maximum(np.abs(pts_a[:, 0] - cx) - hx, 0.0)
            dy = np.maximum(np.abs(pts_a[:, 1] - cy) - hy, 0.0)
            room = min(room, float(np.min(np.hypot(dx, dy))))
        return room

    def place(self, i: int, grasp: str, place: str, *, upright: bool = False) -> Iterator[np.ndarray]:
        """Carry the held object ``i`` over ``place`` (a slot or ``recycle``), lower, release, retreat."""
        cfg, spec = self.cfg, self.sim.specs[i]
        region = PLACES[place]
        # The k-th object into this place stands beside those already there.
        k = sum(1 for j in range(len(self.sim.specs)) if j != i and region.contains_xy(self.sim.object_pose(j)[0][:2]))
        dx, dy = PLACE_OFFSETS[min(k, len(PLACE_OFFSETS) - 1)]
        if place == "recycle":
            dy = -abs(dy)  # the bin is on the robot's right: "far" is -y
        cx, cy = region.center[0] + dx, region.center[1] + dy
        phi = float(np.arctan2(cy, cx))
        rot = rot_top(phi) if grasp == "top" else rot_side(phi)
        tcp, _ = self._fk(self.q)
        obj, _ = self.sim.object_pose(i)
        hold_dz = float(tcp[2] - obj[2])  # TCP height above the object's centre while held
        if place == "recycle":
            bottom_z = region.wall_z + 0.03
        else:
            bottom_z = region.floor_z + 0.008
        goal = np.array([cx, cy, bottom_z + spec.height_m / 2 + hold_dz])
        high = np.array([cx, cy, max(cfg.lift_z_m, goal[2] + 0.1)])
        # Solve the low goal first (all seeds), carry that posture up to the point above it and
        # go there in joint space at carry height; then straight down in the same family.
        if upright:
            # A container that still holds liquid stays upright all the way (per-step IK).
            yield from self.carry(high, rot)
            yield from self.carry(goal, rot, duration_s=1.2)
        else:
            q_goal = self.solve(goal, rot)
            q_high, _ = self.sim.solve_ik(high, rot, q_goal, scratch=self._scratch, iters=150, rest=q_goal)
            yield from self.transit(q_high, duration_s=max(1.0, float(np.linalg.norm(high - tcp)) / cfg.speed_m_s,
                                                           float(np.max(np.abs(q_high - self.q))) / 1.2))
            yield from self.move_to_q(q_goal, duration_s=1.2)
        yield from self.idle(4)  # let the swing of the carry die out before letting go
        yield from self.grip(min(MAX_WIDTH, 2 * spec.radius_m + cfg.open_margin_m))
        # Straight up: the open fingers slide past the object's top (retreating backwards
        # through a full slot would sweep the hand across the object in front).
        retreat = goal + [0, 0, 0.06 + (spec.height_m if grasp == "side" else 0.06)]
        yield from self.move(retreat, rot, duration_s=0.8)

    def pour(self, i: int) -> Iterator[np.ndarray]:
        """Carry the side-grasped object ``i`` over the sink, tilt until it runs dry, tilt back."""
        cfg, spec = self.cfg, self.sim.specs[i]
        cx, cy = SINK.center
        phi = float(np.arctan2(cy, cx))
        rot = rot_side(phi)
        tilted = rot_about_z(rot, -cfg.pour_angle_rad)
        # The spout is about half the height from the grasp along the container axis (TCP x).
        reach = spec.height_m / 2 + spec.radius_m
        axis_tilted = tilted[:, 0]
        centre = np.array([cx, cy, SINK.wall_z + 0.22])
        tcp_goal = centre - np.array([axis_tilted[0], axis_tilted[1], 0.0]) * reach
        yield from self.carry(tcp_goal, rot)
        yield from self.carry(tcp_goal, tilted, duration_s=1.5)
        waited = 0
        limit = int(cfg.pour_max_s * CONTROL_HZ)
        while self.sim.content_left[i] > 0.01 * max(spec.content_mass_kg, 1e-9) and waited < limit:
            waited += 1
            yield self._action()
        # Rise while still tilted, then tilt back up there: the way back never crosses the way
        # down (a tilt back that rose as it turned passed about a centimetre from the tilting-down
        # states at the same angle, and a state policy averaged "tilt on" and "tilt back" into a hold)
        top = tcp_goal + np.array([0.0, 0.0, cfg.pour_lift_m])
        yield from self.carry(top, tilted, duration_s=0.8)
        yield from self.carry(top, rot, duration_s=1.2)

    def open_box(self, i: int) -> Iterator[np.ndarray]:
        """Grasp the knob of box ``i`` from the top and pull the tray out towards the robot."""
        cfg = self.cfg
        pos, rot_b = self.sim.object_pose(i)
        hx, _, hz = BOX_SIZE
        knob = pos + rot_b @ np.array([-hx - 0.022, 0.0, hz - 0.004])
        phi = float(np.arctan2(knob[1], knob[0]))
        rot = rot_top(phi)
        grasp_p = knob + np.array([0.0, 0.0, 0.006])
        yield from self.grip(0.05, 2)
        yield from self.move_joint(grasp_p + [0, 0, cfg.approach_m], rot)
        yield from self.move(grasp_p, rot, duration_s=0.8)
        yield from self.idle(cfg.grasp_dwell_steps)
        yield from self.grip(0.022 - cfg.squeeze_m)
        pull = -rot_b[:, 0] * (2 * hx - 0.03)
        yield from self.move(grasp_p + pull, rot, duration_s=2.0)
        yield from self.grip(0.05)
        yield from self.move(grasp_p + pull + [0, 0, 0.12], rot, duration_s=0.8)

    def recycle_after_pour(self, i: int) -> Iterator[np.ndarray]:
        yield from self.place(i, "side", "recycle")

