"""The scene simulation: FR3 under joint-position control, a grasp model, a pour model,
contact events for the microphones, and offscreen cameras.

Control: one call of :meth:`SceneSim.step` is one 15 Hz policy step (``substeps`` physics steps).
The 7 arm joints follow position targets through the FR3's position actuators; the gripper
follows a width target (0 .. 0.08 m).

Grasp model (a departure from pure contact physics, to keep CPU simulation fast and stable):
when the commanded width is below the object's width and both finger pads touch the object, a
weld holds it to the hand. The grasp holds while the load ``m |a - g|`` stays under its
friction capacity ``2 mu N``, where ``N`` is the squeeze force (``K_GRIP`` N/m times how far
the command closes past the object's width, at most ``F_GRIP_MAX``) and, for a *top* grasp on
a *deformable filled* container, at most ``N_SOFT_TOP``: the thin shoulder collapses under the
pads. Past capacity the weld lets go and the object falls under physics: slips and drops are
physical consequences of mass, grip and acceleration, not random draws.

Pour model: a container with liquid or granular content tilted by ``theta`` keeps at most the
volume below its rim (``retained_fraction``); the excess leaves through the lowest rim point at
a finite rate, into the sink if that point is above the sink, else it is spilled. The body's
mass follows the content that is left.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display; must precede import mujoco

import mujoco  # noqa: E402
import numpy as np

from tactilecli.errors import ConfigError
from tactilecli.scenes._spec import FRICTION, SceneObjectSpec
from tactilecli.scenes.build import BOX_SIZE, HOME_Q, build_scene_xml
from tactilecli.scenes.kinematics import dls_ik
from tactilecli.scenes.layout import SINK, region_of

__all__ = ["ATTEMPT_WIDTH_STEP_M", "Attempts", "ContactEvent", "GraspState", "SceneSim", "retained_fraction"]

CONTROL_HZ = 15
MAX_WIDTH = 0.08
K_GRIP = 2500.0       # N per m the command closes past the object's width
F_GRIP_MAX = 40.0     # N, squeeze force limit
N_SOFT_TOP = 0.5      # N, what a top grasp on a filled deformable shell can press before it collapses
POUR_TAU_S = 0.35     # s, time constant of the outflow
FILL_HEIGHT = {"empty": 0.0, "half": 0.5, "full": 0.9}
ATTEMPT_WIDTH_STEP_M = 0.01  # a commanded width change this large is a close / an open
NEAR_OBJECT_M = 0.05         # a close counts for an object whose surface (or knob) is this near the TCP


def _region_under(xy: np.ndarray) -> str:
    return region_of(xy, margin=0.03)


def _knob_of(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """World position (3,) of the tray knob of a box whose body pose is ``pos``, ``rot``."""
    hx, _, hz = BOX_SIZE
    return pos + rot @ np.array([-hx - 0.022, 0.0, hz - 0.004])


def _tilt_of(rot: np.ndarray) -> float:
    """Angle [rad] between the axis of a body whose rotation is ``rot`` and the vertical."""
    return float(np.arccos(np.clip(rot[2, 2], -1.0, 1.0)))


def retained_fraction(theta: float, *, radius: float, height: float) -> float:
    """Fraction of a cylinder's volume below its rim when tilted by ``theta`` rad from upright.

    Exact while the rim plane crosses both walls (``tan theta <= H / 2R``); beyond, the wedge
    approximation ``0.5 (H / (2 R tan theta))^2`` (continuous, zero at 90 degrees).
    """
    if theta <= 0:
        return 1.0
    if theta >= np.pi / 2:
        return 0.0
    t = np.tan(theta)
    k = height / (2 * radius)
    if t <= k:
        return float(1.0 - radius * t / height)
    return float(0.5 * (k / t) ** 2)


@dataclass
class ContactEvent:
    """One substep's contact excitation of object ``obj``.

    t_s: simulation time [s]; impulse_ns: rise of the normal force times the substep [N s]
    (an impact); slip: sliding speed x normal force at the pads [N m/s] (friction noise, only
    on rows with ``target == -1``); finger: 0 pads, -1 furniture; target: 0 the container's
    modes, 1 the table's, -1 a friction-noise row.
    """

    t_s: float
    impulse_ns: float
    slip: float
    material: str
    finger: int
    obj: int
    target: int


@dataclass
class GraspState:
    """What the hand holds and how it got hold of it."""

    index: int = -1
    kind: str = ""          # top | side | oblique | knob
    normal_force_n: float = 0.0
    history: list[dict[str, object]] = field(default_factory=list)


@dataclass
class Attempts:
    """What the robot *commanded*, whether or not a grasp held: the strategy it attempted.

    ``events``: per commanded close (the width target drops by ``ATTEMPT_WIDTH_STEP_M`` from
    its last high) ``{"event": "close", "t_s", "object", "kind", "tcp", "offsets", "tilts_deg"}``
    with ``object`` the object whose surface (a box: its knob) is within ``NEAR_OBJECT_M`` of
    the TCP (-1: none), ``kind`` the hand's approach axis (top / side / oblique, knob for a
    box), and per object the TCP minus its body centre (a box: its knob) in world axes (m) and
    its tilt from the vertical (degrees) at that moment; per
    commanded open after a close ``{"event": "open", "t_s", "object", "region", "tcp"}``
    with the region under the hand. ``tilted_over_sink[i]``: while the gripper was closed
    after a close near object ``i``, the object *as if it were held* (the hand's motion applied
    to its pose at the close) was tilted past 45 degrees with its centre over the sink.
    """

    events: list[dict[str, object]] = field(default_factory=list)
    tilted_over_sink: list[bool] = field(default_factory=list)

    def first_close(self, i: int) -> dict[str, object] | None:
        return next((e for e in self.events if e["event"] == "close" and e["object"] == i), None)

    def nearest_close(self, i: int) -> dict[str, object] | None:
        """Where the commanded close nearest object ``i`` closed, for telling why a grasp never
        held: ``{"t_s", "kind", "near", "offset_m", "object_tilt_deg"}`` (``near``: the close
        counted for this object; ``offset_m``: the TCP minus the object's centre, a box: its
        knob, in world axes), or None when the gripper never closed."""
        closes = [e for e in self.events if e["event"] == "close"]
        if not closes:
            return None
        e = min(closes, key=lambda c: float(np.linalg.norm(np.asarray(c["offsets"])[i])))
        return {"t_s": e["t_s"], "kind": e["kind"], "near": e["object"] == i,
                "offset_m": e["offsets"][i], "object_tilt_deg": e["tilts_deg"][i]}  # type: ignore[index]

    def open_after(self, close: dict[str, object]) -> dict[str, object] | None:
        """The first open that follows ``close``."""
        k = self.events.index(close)
        return next((e for e in self.events[k + 1:] if e["event"] == "open"), None)


class SceneSim:
    """A built scene, stepped at 15 Hz.

    objects: (spec, body-centre xyz (3,) m, yaw rad) per object.
    image_size: (H, W) of both cameras.
    """

    def __init__(
        self,
        objects: list[tuple[SceneObjectSpec, np.ndarray, float]],
        *,
        image_size: tuple[int, int] = (96, 96),
        substeps: int = 33,
        furniture: tuple[str, ...] = ("shelf", "bin", "sink"),
    ) -> None:
        if image_size[0] < 16 or image_size[1] < 16:
            raise ConfigError(f"image_size {image_size}: expected at least 16 x 16 pixels")
        self.specs = [o[0] for o in objects]
        names = {"shelf": ("liquid", "granular", "solid"), "bin": ("recycle",), "sink": ("sink",)}
        self.furniture_names = {n for f in furniture for n in names[f]}
        self.build = build_scene_xml(objects, image_size=image_size,
                                     timestep=1.0 / (CONTROL_HZ * substeps), furniture=furniture)
        self.model = mujoco.MjModel.from_xml_string(self.build.xml)
        self.data = mujoco.MjData(self.model)
        self.substeps = substeps
        self.image_size = image_size
        m = self.model
        self._arm_q = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"fr3_joint{i}")]
                                for i in range(1, 8)])
        self._arm_v = np.array([m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"fr3_joint{i}")]
                                for i in range(1, 8)])
        self._finger_q = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]
                                   for n in ("finger_joint1", "finger_joint2")])
        self.jnt_range = m.jnt_range[[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"fr3_joint{i}")
                                      for i in range(1, 8)]].copy()
        self.tcp = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        self.hand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hand")
        self.bodies = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in self.build.object_bodies]
        self.grasp_body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{n}_tray") if s.shape == "box" else b
                           for n, s, b in zip(self.build.object_bodies, self.specs, self.bodies)]
        self.eqs = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"grasp{i}") for i in range(len(self.specs))]
        self._pad_finger: dict[int, int] = {}
        for g in range(m.ngeom):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if name.startswith("left_finger_pad"):
                self._pad_finger[g] = 0
            elif name.startswith("right_finger_pad"):
                self._pad_finger[g] = 1
        self._geom_object = {g: i for i, b in enumerate(self.bodies) for g in range(m.ngeom)
                             if m.geom_bodyid[g] == b or (self.specs[i].shape == "box" and m.geom_bodyid[g] == self.grasp_body[i])}
        self._geom_obj = np.full(m.ngeom, -1, dtype=np.int64)
        for g, i in self._geom_object.items():
            self._geom_obj[g] = i
        self._geom_pad = np.full(m.ngeom, -1, dtype=np.int64)
        for g, f in self._pad_finger.items():
            self._geom_pad[g] = f
        self._hand_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] in
                            {self.hand, *(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in ("left_finger", "right_finger"))}}
        self._base_mass = m.body_mass.copy()
        self._base_inertia = m.body_inertia.copy()
        self.content_left = np.array([s.content_mass_kg for s in self.specs])
        self.poured_kg = np.zeros(len(self.specs))
        self.spilled_kg = np.zeros(len(self.specs))
        self.pour_attempted = np.zeros(len(self.specs), dtype=bool)
        self.grasp = GraspState()
        self.attempts = Attempts(tilted_over_sink=[False] * len(self.specs))
        self._w_high = MAX_WIDTH   # highest commanded width since the last close
        self._w_low = 0.0          # lowest commanded width since the last close
        self._w_close = 0.0        # commanded width at the last close
        self._closed = False
        self._close_ref: tuple[int, np.ndarray, np.ndarray] | None = None  # object, relative pos, axis in hand frame
        self.target = np.zeros(8)
        self._prev_tcp_vel = np.zeros(3)
        self._prev_pad_f = np.zeros(len(self.specs))
        self._prev_env_f = np.zeros(len(self.specs))
        self._slip_count = 0
        self._blocked: set[int] = set()
        self.unstable = False
        self.update_mass = False  # live mass changes upset the weld (constraint scaling is set at compile time)
        self.t_s = 0.0
        self._renderer: mujoco.Renderer | None = None
        self.reset_arm(HOME_Q, MAX_WIDTH)

    # ------------------------------------------------------------------ state

    def reset_arm(self, q: tuple[float, ...] | np.ndarray, width: float) -> None:
        d = self.data
        d.qpos[self._arm_q] = q
        d.qpos[self._finger_q] = width / 2
        d.ctrl[:7] = q
        d.ctrl[7] = width / MAX_WIDTH * 255.0
        self.target = np.concatenate([np.asarray(q, dtype=float), [width]])
        mujoco.mj_forward(self.model, d)

    def qpos(self) -> np.ndarray:
        """(8,) float: 7 joint positions [rad] + gripper width [m]."""
        d = self.data
        return np.concatenate([d.qpos[self._arm_q], [d.qpos[self._finger_q].sum()]])

    def qvel(self) -> np.ndarray:
        return np.asarray(self.data.qvel[self._arm_v]).copy()

    def object_pose(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Body centre xyz (3,) m and rotation matrix (3, 3) of object ``i``."""
        b = self.bodies[i]
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()

    def tilt(self, i: int) -> float:
        """Angle between object ``i``'s axis and the vertical [rad]."""
        return _tilt_of(self.object_pose(i)[1])

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.data.site_xpos[self.tcp].copy(), self.data.site_xmat[self.tcp].reshape(3, 3).copy()

    def tray_opening(self, i: int) -> float:
        """How far the tray of box ``i`` is pulled out [m] (0 closed)."""
        j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, f"obj{i}_slide")
        return float(self.data.qpos[self.model.jnt_qposadr[j]]) if j >= 0 else 0.0

    def object_speed(self, i: int) -> float:
        v = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self.bodies[i], v, 0)
        return float(np.linalg.norm(v[3:]))

    # ------------------------------------------------------------------ control

    def step(self, action: np.ndarray) -> list[ContactEvent]:
        """One 15 Hz control step towards ``action`` (8,): joint targets [rad] + width [m]."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (8,) or not np.all(np.isfinite(a)):
            raise ConfigError(f"action {np.array2string(a, precision=3)}: expected 8 finite values (7 joints rad, width m)")
        a = a.copy()
        a[:7] = np.clip(a[:7], self.jnt_range[:, 0], self.jnt_range[:, 1])
        a[7] = float(np.clip(a[7], 0.0, MAX_WIDTH))
        self.target = a
        d, m = self.data, self.model
        d.ctrl[:7] = a[:7]
        d.ctrl[7] = a[7] / MAX_WIDTH * 255.0
        events: list[ContactEvent] = []
        dt = m.opt.timestep
        for _ in range(self.substeps):
            mujoco.mj_step(m, d)
            self.t_s += dt
            self._collect_contacts(events, dt)
        if not self.unstable and (d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
                                  or not np.all(np.isfinite(d.qpos)) or np.abs(d.qvel).max() > 50.0):
            # MuJoCo resets a diverged state to qpos0; the episode cannot be judged any more.
            self.unstable = True
            self.grasp.history.append({"t_s": round(self.t_s, 4), "event": "diverged", "object": -1})
        self._update_grasp()
        self._update_pour()
        self._update_attempts()
        return events

    def _collect_contacts(self, out: list[ContactEvent], dt: float) -> None:
        """Per object this substep: normal force from the pads and from everything else, and the
        sliding speed at the pads; an increase of the normal force is an impact."""
        m, d = self.model, self.data
        n = len(self.specs)
        pad_f = np.zeros(n)
        env_f = np.zeros(n)
        slip = np.zeros(n)
        if d.ncon:
            con = d.contact
            g1, g2 = np.asarray(con.geom1), np.asarray(con.geom2)
            o1, o2 = self._geom_obj[g1], self._geom_obj[g2]
            hit = (o1 >= 0) | (o2 >= 0)
            if hit.any():
                addr = np.asarray(con.efc_address)
                fn = np.where(addr >= 0, np.abs(d.efc_force[np.maximum(addr, 0)]), 0.0)
                obj = np.where(o1 >= 0, o1, o2)
                other = np.where(o1 >= 0, g2, g1)
                pad = self._geom_pad[other] >= 0
                sel_pad = hit & pad
                sel_env = hit & ~pad
                np.add.at(pad_f, obj[sel_pad], fn[sel_pad])
                np.add.at(env_f, obj[sel_env], fn[sel_env])
                for k in np.flatnonzero(sel_pad & (fn > 0.05)):
                    v1, v2 = np.zeros(6), np.zeros(6)
                    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, int(g1[k]), v1, 0)
                    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, int(g2[k]), v2, 0)
                    rel = v1[3:] - v2[3:]
                    normal = np.asarray(con.frame[k, :3])
                    slip[obj[k]] = max(slip[obj[k]], float(np.linalg.norm(rel - np.dot(rel, normal) * normal)))
        rise_pad = pad_f - self._prev_pad_f
        rise_env = env_f - self._prev_env_f
        for i in np.flatnonzero((rise_pad > 0.05) | (rise_env > 0.05) | (slip > 1e-3)):
            mat = self.specs[i].material
            if rise_pad[i] > 0.05:
                out.append(ContactEvent(self.t_s, rise_pad[i] * dt, slip[i], mat, 0, int(i), 0))
            if rise_env[i] > 0.05:
                out.append(ContactEvent(self.t_s, rise_env[i] * dt, 0.0, mat, -1, int(i), 1))
            if slip[i] > 1e-3 and pad_f[i] > 0:
                out.append(ContactEvent(self.t_s, 0.0, slip[i] * pad_f[i], mat, 0, int(i), -1))
        self._prev_pad_f = pad_f
        self._prev_env_f = env_f

    # ------------------------------------------------------------------ grasp model

    def _object_width(self, i: int) -> float:
        return 0.022 if self.specs[i].shape == "box" else 2 * self.specs[i].radius_m

    def _pads_touching(self) -> dict[int, set[int]]:
        touching: dict[int, set[int]] = {}
        d = self.data
        for k in range(d.ncon):
            c = d.contact[k]
            for ga, gb in ((int(c.geom1), int(c.geom2)), (int(c.geom2), int(c.geom1))):
                if ga in self._pad_finger and gb in self._geom_object:
                    touching.setdefault(self._geom_object[gb], set()).add(self._pad_finger[ga])
        return touching

    def _grasp_kind(self, i: int) -> str:
        if self.specs[i].shape == "box":
            return "knob"
        _, rot = self.tcp_pose()
        approach = rot[:, 2]
        if approach[2] < -0.8:
            return "top"
        if abs(approach[2]) < 0.4:
            return "side"
        return "oblique"

    def _capacity(self, i: int, kind: str, squeeze_m: float) -> tuple[float, float]:
        spec = self.specs[i]
        normal = min(F_GRIP_MAX, K_GRIP * max(squeeze_m, 0.0))
        if kind == "top" and spec.rigidity == "deformable" and self.content_left[i] > 0.05 * max(spec.content_mass_kg, 1e-9) and spec.filled:
            normal = min(normal, N_SOFT_TOP)
        mu = FRICTION.get(spec.material, 0.5)
        return 2.0 * mu * normal, normal

    def _update_grasp(self) -> None:
        m, d = self.model, self.data
        g = self.grasp
        width_cmd = float(self.target[7])
        for i in list(self._blocked):
            if width_cmd > self._object_width(i) + 0.002:
                self._blocked.discard(i)
        if g.index >= 0:
            i = g.index
            if width_cmd >= self._object_width(i):
                # Fingers commanded open to the object's width or wider: no squeeze, no normal
                # force; the hand let go. (A slip is a load above a positive grip's capacity.)
                self._release("opened")
                return
            cap, _ = self._capacity(i, g.kind, self._object_width(i) - width_cmd)
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self.tcp, vel, 0)
            acc = (vel[3:] - self._prev_tcp_vel) * CONTROL_HZ
            self._prev_tcp_vel = vel[3:].copy()
            mass = float(m.body_subtreemass[self.grasp_body[i]])
            load = mass * float(np.linalg.norm(acc - m.opt.gravity))
            if self.specs[i].shape == "box":
                load += float(m.dof_frictionloss[m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"obj{i}_slide")]])
            if load > cap:
                self._slip_count += 1
                if self._slip_count >= 2:
                    self._release("slipped", load_n=load, capacity_n=cap)
            else:
                self._slip_count = 0
            return
        for i, fingers in self._pads_touching().items():
            if fingers == {0, 1} and i not in self._blocked and width_cmd < self._object_width(i) - 0.002:
                kind = self._grasp_kind(i)
                cap, normal = self._capacity(i, kind, self._object_width(i) - width_cmd)
                self._attach(i, kind, normal)
                return

    def _attach(self, i: int, kind: str, normal: float) -> None:
        m, d = self.model, self.data
        eq = self.eqs[i]
        body = self.grasp_body[i]
        # relpose: pose of body2 in body1's frame (pos (3), quat (4)) at the moment of grasping.
        hp, hq = d.xpos[self.hand], d.xquat[self.hand]
        bp, bq = d.xpos[body], d.xquat[body]
        inv = np.zeros(4)
        mujoco.mju_negQuat(inv, hq)
        rel_p = np.zeros(3)
        mujoco.mju_rotVecQuat(rel_p, bp - hp, inv)
        rel_q = np.zeros(4)
        mujoco.mju_mulQuat(rel_q, inv, bq)
        m.eq_data[eq, 0:3] = 0.0
        m.eq_data[eq, 3:6] = rel_p
        m.eq_data[eq, 6:10] = rel_q
        m.eq_data[eq, 10] = 1.0
        d.eq_active[eq] = 1
        self.grasp = GraspState(i, kind, normal, self.grasp.history)
        self.grasp.history.append({"t_s": round(self.t_s, 4), "event": "grasp", "object": i, "kind": kind,
                                   "normal_n": round(normal, 3)})
        self._slip_count = 0
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self.tcp, vel, 0)
        self._prev_tcp_vel = vel[3:].copy()

    def _release(self, why: str, **extra: float) -> None:
        g = self.grasp
        self.data.eq_active[self.eqs[g.index]] = 0
        if why == "slipped":
            self._blocked.add(g.index)  # no re-grasp until the gripper opens again
        pos, _ = self.tcp_pose()
        entry: dict[str, object] = {"t_s": round(self.t_s, 4), "event": why, "object": g.index, "kind": g.kind,
                                    "tcp": [round(float(v), 4) for v in pos]}
        entry.update({k: round(v, 3) for k, v in extra.items()})
        g.history.append(entry)
        self.grasp = GraspState(history=g.history)

    # ------------------------------------------------------------------ attempted strategy

    def _approach_kind(self) -> str:
        _, rot = self.tcp_pose()
        z = float(rot[2, 2])
        return "top" if z < -0.8 else "side" if abs(z) < 0.4 else "oblique"

    def knob_position(self, i: int) -> np.ndarray:
        """World position (3,) of box ``i``'s tray knob."""
        return _knob_of(*self.object_pose(i))

    def _near_object(self, tcp: np.ndarray, poses: list[tuple[np.ndarray, np.ndarray]]) -> int:
        """The object nearest the TCP within NEAR_OBJECT_M of its surface (a box: of its knob), or
        -1; ``poses`` are the objects' :meth:`object_pose`."""
        best, best_d = -1, NEAR_OBJECT_M
        for i, spec in enumerate(self.specs):
            pos, rot = poses[i]
            if spec.shape == "box":
                d = float(np.linalg.norm(tcp - _knob_of(pos, rot)))
            else:
                rel = tcp - pos
                along = float(rel @ rot[:, 2])
                radial = float(np.linalg.norm(rel - along * rot[:, 2]))
                d = float(np.hypot(max(radial - spec.radius_m, 0.0), max(abs(along) - spec.height_m / 2, 0.0)))
            if d < best_d:
                best, best_d = i, d
        return best

    def _update_attempts(self) -> None:
        w = float(self.target[7])
        tcp, rot = self.tcp_pose()
        att = self.attempts
        if not self._closed:
            self._w_high = max(self._w_high, w)
        # A close: the width target drops a step below its last high (or, once closed, a step
        # below the last close: a pre-shaping on air followed by the real close gives two).
        if w < (self._w_close if self._closed else self._w_high) - ATTEMPT_WIDTH_STEP_M:
            self._closed, self._w_low, self._w_close = True, w, w
            poses = [self.object_pose(j) for j in range(len(self.specs))]
            i = self._near_object(tcp, poses)
            kind = "knob" if i >= 0 and self.specs[i].shape == "box" else self._approach_kind()
            offsets, tilts = [], []
            for spec, (pos, orot) in zip(self.specs, poses, strict=True):
                ref = _knob_of(pos, orot) if spec.shape == "box" else pos
                offsets.append([round(float(v), 4) for v in tcp - ref])
                tilts.append(round(float(np.degrees(_tilt_of(orot))), 1))
            att.events.append({"event": "close", "t_s": round(self.t_s, 4), "object": i, "kind": kind,
                               "tcp": [round(float(v), 4) for v in tcp], "offsets": offsets, "tilts_deg": tilts})
            if i >= 0 and self.specs[i].shape != "box":
                pos, orot = poses[i]
                self._close_ref = (i, rot.T @ (pos - tcp), rot.T @ orot[:, 2])
            return
        if not self._closed:
            return
        self._w_low = min(self._w_low, w)
        if w > self._w_low + ATTEMPT_WIDTH_STEP_M:
            self._closed, self._w_high = False, w
            last = next(e for e in reversed(att.events) if e["event"] == "close")
            att.events.append({"event": "open", "t_s": round(self.t_s, 4), "object": last["object"],
                               "region": _region_under(tcp[:2]), "tcp": [round(float(v), 4) for v in tcp]})
            self._close_ref = None
            return
        if self._close_ref is not None:
            i, rel, axis = self._close_ref
            centre = tcp + rot @ rel
            up = float((rot @ axis)[2])
            if up < np.cos(np.radians(45)) and SINK.contains_xy(centre[:2]):
                att.tilted_over_sink[i] = True

    # ------------------------------------------------------------------ pour model

    def _update_pour(self) -> None:
        m = self.model
        dt = 1.0 / CONTROL_HZ
        for i, spec in enumerate(self.specs):
            if spec.shape == "box":
                continue
            if self.content_left[i] <= 0 or spec.content not in ("liquid", "granular"):
                if self.tilt(i) > np.radians(45) and self.grasp.index == i and self._spout_over_sink(i):
                    self.pour_attempted[i] = True
                continue
            theta = self.tilt(i)
            if theta > np.radians(45) and self.grasp.index == i and self._spout_over_sink(i):
                self.pour_attempted[i] = True
            if spec.content == "granular":
                theta = max(0.0, theta - np.radians(25))  # angle of repose holds grains back
            full = spec.content_mass_kg / max(FILL_HEIGHT.get(spec.fill, 0.9), 1e-6)
            keep = full * retained_fraction(theta, radius=spec.radius_m, height=spec.height_m)
            excess = self.content_left[i] - keep
            if excess <= 0:
                continue
            out = excess * (1.0 - np.exp(-dt / POUR_TAU_S))
            self.content_left[i] -= out
            if self._spout_over_sink(i):
                self.poured_kg[i] += out
            else:
                self.spilled_kg[i] += out
            if self.update_mass:
                b = self.bodies[i]
                new_mass = spec.empty_mass_kg + self.content_left[i]
                scale = new_mass / max(self._base_mass[b], 1e-9)
                m.body_mass[b] = new_mass
                m.body_inertia[b] = self._base_inertia[b] * scale

    def _spout_over_sink(self, i: int) -> bool:
        pos, rot = self.object_pose(i)
        spec = self.specs[i]
        axis = rot[:, 2]
        down = np.array([0.0, 0.0, -1.0])
        # The lowest point of the top rim: rim centre plus radius along the downhill direction.
        radial = down - np.dot(down, axis) * axis
        n = np.linalg.norm(radial)
        radial = radial / n if n > 1e-9 else np.zeros(3)
        spout = pos + axis * spec.height_m / 2 + radial * spec.radius_m
        return SINK.contains_xy(spout[:2])

    # ------------------------------------------------------------------ cameras

    def render(self, camera: str) -> np.ndarray:
        """uint8 (H, W, 3) image from camera ``ext`` or ``wrist``."""
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self.model, self.image_size[0], self.image_size[1])
            except Exception as exc:  # MuJoCo raises plain Exceptions when no GL context can be made
                raise ConfigError(
                    f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}: cannot open an offscreen context "
                    f"({exc}); install libegl1 libgl1-mesa-dri or set MUJOCO_GL=osmesa"
                ) from exc
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ kinematics

    def solve_ik(self, pos: np.ndarray, rot: np.ndarray, q0: np.ndarray, *, iters: int = 60,
                 scratch: mujoco.MjData | None = None, rest: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """Joint positions (7,) putting the TCP at ``pos`` (3,) with orientation ``rot`` (3, 3).

        Damped least squares from ``q0``; returns (q, error) with error = position error [m] + 0.05 m/rad x orientation error.
        """
        dd = scratch if scratch is not None else mujoco.MjData(self.model)
        dd.qpos[:] = self.data.qpos
        return dls_ik(self.model, dd, self._arm_q, self._arm_v, self.tcp, self.jnt_range, np.asarray(pos, dtype=float),
                      np.asarray(rot, dtype=float), q0, np.asarray(HOME_Q if rest is None else rest, dtype=float), iters=iters)

