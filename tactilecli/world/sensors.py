"""The sensor model: wrench, velocity and fingertip audio of a held object, from any arm motion.

Input is an end-effector trajectory at ``MOTION_RATE`` (1 kHz): TCP position, orientation and
gripper width (:class:`Motion`), plus the EP events that say which span is which procedure
(they name the surface of a tap: the ceramic for ``tap_cavity``, the table otherwise). Contacts
are found from geometry: the object stands on the table at the first sample; a tap touches the
lowest point its EP reaches; the object is held while the gripper width is below its diameter.

Causal path (see docs/world.md): specific load in the container frame -> content dynamics
(slosh oscillator, friction-damped grain bed, a free piece with play) -> forces on the hand
(+ contact impacts, sliding friction) -> joint-torque estimate (low-pass, bias drift, noise) at
100 Hz; impulses and dense excitations -> modal synthesis -> audio.

Streaming: :class:`SensorModel` keeps every filter state between calls to ``step``, so a driver
can feed it one procedure at a time; :func:`simulate_sensors` runs a whole motion at once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.signal import bilinear, butter, lfilter, lfilter_zi

from tactilecli.world import physics
from tactilecli.world.audio import SAMPLE_RATE, AudioEngine, Excitation, to_int16
from tactilecli.world.objects import ObjectSpec

__all__ = ["MOTION_RATE", "OUT_RATE", "Motion", "SensorModel", "SensorOutput", "simulate_sensors"]

MOTION_RATE = 1000
OUT_RATE = 100
_DEC = MOTION_RATE // OUT_RATE
G_VEC = np.array([0.0, 0.0, -physics.G])
HOLD_MARGIN_M = 2e-4
REST_TOL_M = 3e-4
# Errors of the joint-torque wrench estimate (sources in docs/world.md, "Force"): per-trial offset
# (N, N m), unmodelled load mass (kg) and its offset in the hand (m), pose gradient per axis (N/m,
# N m/m of TCP displacement), drift (stationary sigma, time constant), noise at rest and its growth
# with TCP speed (per m/s) and angular speed (per rad/s); encoder noise on the velocity (m/s).
BIAS_SIGMA = (0.8, 0.8, 0.8, 0.15, 0.15, 0.05)
BIAS_MASS_SIGMA_KG = 0.05
BIAS_COM_SIGMA_M = 0.02
BIAS_POSE_GAIN = (2.0, 2.0, 2.0, 0.3, 0.3, 0.1)
DRIFT_SIGMA = (0.3, 0.3, 0.3, 0.03, 0.03, 0.01)
DRIFT_TAU_S = 120.0
NOISE_SIGMA = (0.03, 0.03, 0.03, 0.006, 0.006, 0.003)
NOISE_PER_M_S = 10.0
NOISE_PER_RAD_S = 3.0
VEL_NOISE_M_S = 1e-4
# squeeze creaks: median first-threshold scale of the stored strain energy (J), its log-normal
# spread between containers, the share of the stored energy one event releases
CREAK_E0_J = 1.0e-3
CREAK_E0_SIGMA = 0.6
CREAK_RELEASE = 0.05
ARM_LEVER_M = 0.5  # TCP speed / joint speed of the arm's proximal joints (reach ~0.5 m over the table)


@dataclass(frozen=True)
class Motion:
    """End-effector motion at ``MOTION_RATE`` Hz; sample i is at ``t0_ns + i * 1e6`` ns.

    position: float64 [shape=(n, 3)] TCP (between the fingertips), base frame (m).
    rotation: float64 [shape=(n, 3, 3)] base-from-tool; tool z points from the hand to the
        object's bottom (down when the gripper points down).
    gripper_width: float64 [shape=(n,)] (m); the object is held while it is below 2 R.
    """

    t0_ns: int
    position: np.ndarray
    rotation: np.ndarray
    gripper_width: np.ndarray

    @property
    def n(self) -> int:
        return int(self.position.shape[0])

    def slice(self, i0: int, i1: int) -> Motion:
        return Motion(self.t0_ns + i0 * 1_000_000, self.position[i0:i1], self.rotation[i0:i1],
                      self.gripper_width[i0:i1])


@dataclass(frozen=True)
class SensorOutput:
    """stamps_ns: int64 [m] at 100 Hz; wrench float64 [m, 6] (fx fy fz tx ty tz, N, N m, base frame,
    moments about the TCP, as the Franka's ``O_F_ext_hat_K``); wrench_k: the same estimate in the
    stiffness frame K at the TCP (``K_F_ext_hat_K``); velocity float64 [m, 6] (vx vy vz wx wy wz,
    m/s, rad/s, base frame); finger_force: float64 [m] (N, the model's squeeze force: no real hand
    reports it, so no driver publishes it); audio int16 [k, n_mics], first sample at audio_t0_ns."""

    stamps_ns: np.ndarray
    wrench: np.ndarray
    velocity: np.ndarray
    finger_force: np.ndarray
    audio: np.ndarray
    audio_t0_ns: int
    wrench_k: np.ndarray


def _oscillator(freq_hz: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """Discrete x'' + 2 zeta w x' + w^2 x = u (bilinear, 1 kHz): x from u."""
    w = 2 * math.pi * freq_hz
    b, a = bilinear([1.0], [1.0, 2 * zeta * w, w * w], fs=MOTION_RATE)
    return b, a


class SensorModel:
    """Streaming sensor model of one object in one trial.

    Args:
        obj: the object; n_mics: fingertip microphones; sample_rate: audio rate (Hz);
        seed: all randomness of the trial (noise, bias, crackle thresholds, gain);
        grasp_depth_m: fingertips below the rim (m); mic_phase_rad: fingertip angle on the wall;
        table_xy: where the object stands (m), for the surface response.
    """

    def __init__(self, obj: ObjectSpec, *, n_mics: int = 2, sample_rate: int = SAMPLE_RATE, seed: int = 0,
                 grasp_depth_m: float = 0.025, mic_phase_rad: float = 0.0,
                 table_xy: tuple[float, float] = (0.5, 0.0)) -> None:
        self.obj = obj
        self.fs = int(sample_rate)
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x5E45]))
        self.audio = AudioEngine(obj, n_mics=n_mics, sample_rate=sample_rate, seed=seed,
                                 mic_phase_rad=mic_phase_rad, table_xy=table_xy)
        H, gd = obj.height_m, min(grasp_depth_m, 0.5 * obj.height_m)
        self.bottom_offset = np.array([0.0, 0.0, H - gd])
        self.cont_com = np.array([0.0, 0.0, H / 2 - gd])
        fill_h = obj.fill_height_m
        self.fill_com = np.array([0.0, 0.0, H - gd - fill_h / 2])
        m_c = obj.content_mass_kg
        # liquid: slosh mode; granular: friction-damped bed; solid: a piece with play
        self.slosh: list[tuple[float, float, float, np.ndarray, np.ndarray]] | None = None
        self.grain: tuple[float, float, float, np.ndarray, np.ndarray] | None = None
        if obj.viscosity_m2_s > 0 and m_c > 0:
            # one first mode per horizontal axis of the container (equal for round bodies)
            self.slosh = [(m1, f, z, *_oscillator(f, z)) for m1, f, z in physics.slosh_modes(obj)]
        elif obj.grain_mass_kg > 0 and m_c > 0:
            mob, f, z = physics.granular_params(obj)
            self.grain = (mob, f, z, *_oscillator(f, z))
        self.piece = m_c if (m_c > 0 and obj.viscosity_m2_s == 0 and obj.grain_mass_kg == 0) else 0.0
        self.osc_zi = np.zeros((2, 2))
        self.prev_pos: np.ndarray | None = None  # last 2 COM/TCP samples for derivatives
        self.prev_rot: np.ndarray | None = None
        self.table_z: float | None = None
        self.was_resting = True
        self.rattle_sign = np.zeros(2)
        bw, aw = butter(2, 25.0, fs=MOTION_RATE)
        self.lp = (bw, aw)
        self.lp_zi = np.zeros((6, 2))
        self.lp_init = False
        # the joint-torque wrench estimate's errors (docs/world.md, "Force"): a per-trial offset, a
        # pose-dependent model error (an unmodelled load mass at an offset in the hand, joint-torque
        # offsets mapped through the pose), a slow drift and noise that grows with joint motion
        self.bias = self.rng.normal(0.0, BIAS_SIGMA)
        self.bias_mass = float(self.rng.normal(0.0, BIAS_MASS_SIGMA_KG))
        self.bias_com = self.rng.normal(0.0, BIAS_COM_SIGMA_M, size=3)
        self.bias_gain = self.rng.normal(0.0, 1.0, size=(6, 3)) * np.array(BIAS_POSE_GAIN)[:, None]
        self.pose_ref: np.ndarray | None = None
        self.drift = self.rng.normal(0.0, DRIFT_SIGMA)
        self.index = 0  # global motion sample index of the next step
        self.audio_index = 0
        self.t0_ns: int | None = None
        # creak/buckling thresholds in the wall's stored strain energy (J): the container's own
        # (from its instance seed: the same container creaks alike from trial to trial), shifted a
        # little per trial (how it sits in the grasp)
        inst = np.random.default_rng(np.random.SeedSequence([int(obj.instance_seed) & 0xFFFFFFFF, 0xC4EA]))
        e0 = CREAK_E0_J * float(np.exp(inst.normal(0.0, CREAK_E0_SIGMA)))
        self.crack = e0 * np.cumsum(inst.exponential(1.0, size=400)) * float(np.exp(self.rng.normal(0.0, 0.1)))
        self.crack_level = 0
        r_patch = 0.5 * min(obj.radius_m, obj.depth_m if obj.shape == "box" else obj.radius_m)
        self.patch_mass = obj.density_kg_m3 * obj.wall_m * math.pi * r_patch**2  # the wall that snaps

    # -------------------------------------------------------------------------------------------
    def step(self, motion: Motion, ep: str = "transit") -> SensorOutput:
        """Simulate one span of motion belonging to one procedure (``ep``)."""
        obj, n = self.obj, motion.n
        dt = 1.0 / MOTION_RATE
        if self.t0_ns is None:
            self.t0_ns = motion.t0_ns
        p, R = motion.position, motion.rotation
        if self.prev_pos is None:
            self.prev_pos = np.repeat(p[:1], 2, axis=0)
            self.prev_rot = np.repeat(R[:1], 2, axis=0)
        p_ext = np.concatenate([self.prev_pos, p])
        R_ext = np.concatenate([self.prev_rot, R])
        com = p_ext + np.einsum("nij,j->ni", R_ext, self.cont_com)
        acc = (com[2:] - 2 * com[1:-1] + com[:-2]) / dt**2  # (n, 3)
        vel = (p_ext[2:] - p_ext[1:-1]) / dt
        self.prev_pos, self.prev_rot = p_ext[-2:].copy(), R_ext[-2:].copy()
        load_b = G_VEC[None, :] - acc  # specific load on the object, base frame
        load_c = np.einsum("nji,nj->ni", R, load_b)  # container frame
        fcom = p_ext + np.einsum("nij,j->ni", R_ext, self.fill_com)
        acc_f = (fcom[2:] - 2 * fcom[1:-1] + fcom[:-2]) / dt**2
        load_f = np.einsum("nji,nj->ni", R, G_VEC[None, :] - acc_f)  # at the contents' centre
        width = motion.gripper_width
        held = width < 2 * obj.radius_m - HOLD_MARGIN_M
        bottom_z = p[:, 2] + R[:, 2, 2] * self.bottom_offset[2]
        if self.table_z is None:
            self.table_z = float(bottom_z[0])
        surface_z = float(bottom_z.min()) if ep in ("tap_table", "tap_cavity") else self.table_z
        resting = (bottom_z <= surface_z + REST_TOL_M) | ~held

        force_c = np.zeros((n, 3))
        m_rigid = obj.total_mass_kg
        lat = load_f[:, :2]
        band_env = np.zeros(n)
        exc_parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        if self.slosh is not None:
            x = np.empty((n, 2))
            for k, (_m1, _f, _z, b, a) in enumerate(self.slosh):
                x[:, k], self.osc_zi[k] = lfilter(b, a, lat[:, k], zi=self.osc_zi[k])
            xd = np.asarray(np.gradient(x, dt, axis=0)) if n > 1 else np.zeros_like(x)  # one axis: one array
            for k, (m1, f, z, _b, _a) in enumerate(self.slosh):
                w = 2 * math.pi * f
                force_c[:, k] += m1 * (w * w * x[:, k] + 2 * z * w * xd[:, k])
            m1 = 0.5 * (self.slosh[0][0] + self.slosh[1][0])
            force_c[:, 2] += m1 * load_c[:, 2]
            m_rigid -= m1
            # slosh noise: the free surface breaks up above ~2 cm/s of wave velocity
            band_env += 0.4 * math.sqrt(m1) * np.maximum(np.hypot(xd[:, 0], xd[:, 1]) - 0.02, 0.0)
        elif self.grain is not None:
            mob, f, z, b, a = self.grain
            w = 2 * math.pi * f
            mu_g = 0.5 * obj.internal_friction * np.abs(load_f[:, 2:3])  # surface grains slide first
            u = np.sign(lat) * np.maximum(np.abs(lat) - mu_g, 0.0)  # grains slide past friction only
            x = np.empty((n, 2))
            for k in range(2):
                x[:, k], self.osc_zi[k] = lfilter(b, a, u[:, k], zi=self.osc_zi[k])
            xd = np.asarray(np.gradient(x, dt, axis=0)) if n > 1 else np.zeros_like(x)  # one axis: one array
            force_c[:, :2] += mob * (w * w * x + 2 * z * w * xd)
            force_c[:, 2] += mob * load_c[:, 2]
            m_rigid -= mob
            speed = np.hypot(xd[:, 0], xd[:, 1])
            band_env += 1.0 * math.sqrt(mob) * speed
            # grain collisions on the wall: Poisson clicks, rate grows with grain speed and count
            n_grains = mob / obj.grain_mass_kg
            rate = np.minimum(n_grains, 3000.0) * speed * 2.0
            counts = self.rng.poisson(np.minimum(rate * dt, 2.0))
            hit = np.flatnonzero(counts)
            if hit.size:
                j = obj.grain_mass_kg * np.maximum(speed[hit], 0.01) * 8.0 * np.sqrt(
                    np.maximum(rate[hit] * dt, 1.0) / np.maximum(counts[hit], 1))
                exc_parts.append((hit, j, np.full(hit.size, 1e-4), np.zeros(hit.size)))
        if self.piece > 0 and obj.piece_play_m > 0:
            rt = self._rattles(lat, held & ~resting)
            if rt is not None:
                exc_parts.append(rt)
        force_c += m_rigid * load_c
        force_b = np.einsum("nij,nj->ni", R, force_c)
        force_b[resting, 2] = 0.0 * force_b[resting, 2]  # the surface carries the weight
        force_b[~held] = 0.0
        lever = np.einsum("nij,j->ni", R, self.cont_com)
        torque_b = np.cross(lever, force_b)

        # contacts: touch-downs of the held object
        res_prev = np.concatenate([[self.was_resting], resting[:-1]])
        touch = np.flatnonzero(resting & ~res_prev & held)
        self.was_resting = bool(resting[-1])
        vz = np.diff(bottom_z, prepend=bottom_z[0]) / dt
        surface = "ceramic" if ep == "tap_cavity" else "table"
        contact_f = np.zeros(n)
        for i in touch:
            v = float(max(-vz[max(i - 15, 0):i + 1].min(), 0.0))
            if v < 1e-3:
                continue
            imp = physics.impact(obj, v, surface)
            k = max(int(round(imp.duration_s * MOTION_RATE)), 1)
            shape = np.sin(np.pi * (np.arange(k) + 0.5) / k)
            shape *= imp.impulse_ns / (shape.sum() * dt)
            end = min(int(i) + k, n)
            contact_f[i:end] += shape[: end - i]
            exc_parts.append((np.array([i]), np.array([imp.impulse_ns]), np.array([imp.duration_s]),
                              np.array([2 if surface == "ceramic" else 1])))
            if self.piece > 0:  # the piece inside keeps moving and strikes the bottom
                delay = min(int(obj.piece_play_m / max(v, 0.05) * MOTION_RATE) + 1, 30)
                if i + delay < n:
                    exc_parts.append((np.array([i + delay]), np.array([self.piece * v * 1.2]),
                                      np.array([2e-4]), np.array([0])))
        force_b[:, 2] += contact_f
        torque_b += np.cross(np.einsum("nij,j->ni", R, self.bottom_offset), np.c_[np.zeros((n, 2)), contact_f])

        # sliding: Coulomb friction on the table while the held object stands on it
        slide = held & resting & (np.hypot(vel[:, 0], vel[:, 1]) > 1e-3)
        fric_env = np.zeros(n)
        if slide.any():
            vh = vel[:, :2]
            sp = np.hypot(vh[:, 0], vh[:, 1])
            normal = obj.total_mass_kg * physics.G
            ff = -obj.friction * normal * np.tanh(sp / 2e-3)[:, None] * vh / np.maximum(sp, 1e-9)[:, None]
            force_b[:, :2] += ff * slide[:, None]
            fric_env = slide * 0.25 * obj.friction * normal * np.power(sp, 0.8)
        # squeezing: finger force and wall deformation; the wall creaks and buckles as its stored
        # strain energy (1/2 F d) crosses the container's thresholds; each event releases a share of
        # the stored energy into the snapping wall patch: impulse sqrt(2 m_patch dE)
        closure = np.where(held, 2 * obj.radius_m - width, 0.0)
        finger_f, dent = physics.squeeze(obj, closure)
        energy = 0.5 * finger_f * dent
        level = np.searchsorted(self.crack, energy)
        prev_level = np.concatenate([[self.crack_level], level[:-1]])
        self.crack_level = int(level[-1])
        pops = np.flatnonzero(level != prev_level)
        if pops.size:
            up = level[pops] > prev_level[pops]
            d_e = CREAK_RELEASE * energy[pops] * np.where(up, 1.0, 0.35) * np.abs(level[pops] - prev_level[pops])
            j = np.sqrt(2.0 * self.patch_mass * d_e)
            exc_parts.append((pops, j, np.full(pops.size, 3e-4), np.zeros(pops.size)))

        # joint-torque wrench estimate: low-pass, 100 Hz, bias drift, noise
        raw = np.c_[force_b, torque_b]
        if not self.lp_init:
            self.lp_zi = lfilter_zi(*self.lp)[None, :] * raw[0][:, None]
            self.lp_init = True
        est = np.empty_like(raw)
        for c in range(6):
            est[:, c], self.lp_zi[c] = lfilter(*self.lp, raw[:, c], zi=self.lp_zi[c])
        gidx = self.index + np.arange(n)
        pick = np.flatnonzero(gidx % _DEC == 0)
        m = pick.size
        Rk = R_ext[2:]
        Rp = R_ext[1:-1]
        W = np.einsum("nij,nkj->nik", Rk[pick] - Rp[pick], Rk[pick]) / dt
        ang = np.c_[W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0], W[:, 1, 0] - W[:, 0, 1]] / 2
        if self.pose_ref is None:
            self.pose_ref = p[0].copy()
        R_pick = R[pick]
        # pose-dependent model error: constant in a fixed pose, changing as the arm moves
        dpos = p[pick] - self.pose_ref
        grav = self.bias_mass * G_VEC
        bias = np.empty((m, 6))
        bias[:, :3] = self.bias[:3] + grav + dpos @ self.bias_gain[:3].T
        bias[:, 3:] = (self.bias[3:] + np.cross(np.einsum("nij,j->ni", R_pick, self.bias_com), grav)
                       + dpos @ self.bias_gain[3:].T)
        # slow drift: a first-order Gauss-Markov process per axis (time constant DRIFT_TAU_S)
        a_d = math.exp(-1.0 / (OUT_RATE * DRIFT_TAU_S))
        drift = np.empty((m, 6))
        if m:
            eps = self.rng.standard_normal((m, 6)) * (np.array(DRIFT_SIGMA) * math.sqrt(1 - a_d * a_d))
            drift, _ = lfilter([1.0], [1.0, -a_d], eps, axis=0, zi=(a_d * self.drift)[None, :])
            self.drift = drift[-1].copy()
        # noise: a floor at rest, more while the joints move (friction the model does not capture)
        speed_pick = np.linalg.norm(vel[pick], axis=1)
        ang_pick = np.linalg.norm(ang, axis=1)
        scale = 1.0 + NOISE_PER_M_S * speed_pick + NOISE_PER_RAD_S * ang_pick
        noise = self.rng.standard_normal((m, 6)) * np.array(NOISE_SIGMA) * scale[:, None]
        wrench = est[pick] + bias + drift + noise
        # the same estimate in the stiffness frame K (the TCP): K_F_ext_hat_K = R^T O_F_ext_hat_K
        wrench_k = np.c_[np.einsum("nji,nj->ni", R_pick, wrench[:, :3]), np.einsum("nji,nj->ni", R_pick, wrench[:, 3:])]
        # velocity O_dP_EE from the measured joints: the motion itself at each published instant
        # (the arm tracks its 1 kHz command within encoder resolution), plus encoder noise
        lin = vel[pick] + self.rng.normal(0.0, VEL_NOISE_M_S, size=(m, 3))
        stamps = motion.t0_ns + pick.astype(np.int64) * 1_000_000

        # audio for this span
        a0 = self.audio_index
        a1 = int((self.index + n) * self.fs // MOTION_RATE)
        na = a1 - a0
        # audio sample a takes motion sample clip(a * MOTION_RATE // fs - index, 0, n - 1): motion
        # sample j repeats for the audio samples from ceil((index + j) fs / MOTION_RATE) on
        first = -((-(self.index + np.arange(1, n, dtype=np.int64)) * self.fs) // MOTION_RATE)
        counts = np.diff(np.concatenate([[a0], np.clip(first, a0, a1), [a1]]))

        def to_audio(v: np.ndarray) -> np.ndarray:
            return np.repeat(v, counts)

        if exc_parts:
            smp = np.concatenate([e[0] for e in exc_parts])
            exc = Excitation(
                ((self.index + smp) * self.fs // MOTION_RATE - a0 + self.rng.integers(0, self.fs // MOTION_RATE,
                                                                                        smp.size)).astype(np.int64),
                np.concatenate([e[1] for e in exc_parts]).astype(np.float64),
                np.concatenate([e[2] for e in exc_parts]).astype(np.float64),
                np.concatenate([e[3] for e in exc_parts]).astype(np.int8))
        else:
            exc = Excitation.empty()
        speed_1k = np.linalg.norm(vel, axis=1)
        ang_1k = np.sqrt(np.sum((R_ext[2:] - R_ext[1:-1]) ** 2, axis=(1, 2)) / 2.0) / dt
        motor_1k = 0.15 + np.minimum(speed_1k / 0.1, 8.0) + 0.3 * np.minimum(ang_1k, 10.0)
        noise_env: dict[str, np.ndarray] = {}
        if fric_env.any():
            noise_env["friction"] = to_audio(fric_env)
        if band_env.any():
            noise_env["band"] = to_audio(band_env)
        joint_1k = speed_1k / ARM_LEVER_M + ang_1k  # a representative joint speed (rad/s)
        audio = self.audio.render(na, exc, motor_env=to_audio(motor_1k), noise_env=noise_env,
                                  joint_speed=to_audio(joint_1k))
        audio_t0 = self.t0_ns + int(round(a0 * 1e9 / self.fs))
        self.index += n
        self.audio_index = a1
        vel6 = np.c_[lin, ang]
        return SensorOutput(stamps, wrench, vel6, finger_f[pick], to_int16(audio), audio_t0, wrench_k)

    def _rattles(self, lat: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """Wall impacts of a solid piece with play: each reversal of the lateral load throws it
        across the gap (flight time sqrt(2 gap / a), impact speed sqrt(2 gap a))."""
        obj = self.obj
        gap = obj.piece_play_m
        th = 0.8
        idx_all, j_all = [], []
        n = lat.shape[0]
        for k in range(2):
            u = lat[:, k]
            s = np.where(u > th, 1.0, np.where(u < -th, -1.0, 0.0))
            nz = np.flatnonzero(s)
            if nz.size == 0:
                continue
            seq = s[nz]
            prev = np.concatenate([[self.rattle_sign[k]], seq[:-1]])
            flips = nz[(seq != prev) & (prev != 0)]
            self.rattle_sign[k] = seq[-1]
            flips = flips[free[flips]]
            for i in flips:
                a = float(np.mean(np.abs(u[i:i + 40])))
                tf = math.sqrt(2 * gap / max(a, 1e-3))
                hit = i + int(tf * MOTION_RATE)
                if hit < n:
                    v = min(math.sqrt(2 * gap * a), 1.5)
                    idx_all.append(hit)
                    j_all.append(self.piece * v * 1.4)
        if not idx_all:
            return None
        i = np.array(idx_all)
        return (i, np.array(j_all), np.full(i.size, 2e-4), np.zeros(i.size))


class _EpEvent(Protocol):
    """What simulate_sensors reads of an EP event (e.g. tactilecli.recording.types.EpEvent)."""

    @property
    def t_ns(self) -> int: ...
    @property
    def ep(self) -> object: ...
    @property
    def kind(self) -> str: ...


def simulate_sensors(obj: ObjectSpec, motion: Motion, events: Sequence[_EpEvent] = (), *,
                     sample_rate: int = SAMPLE_RATE, n_mics: int = 2, seed: int = 0,
                     grasp_depth_m: float = 0.025, mic_phase_rad: float = 0.0,
                     table_xy: tuple[float, float] | None = None) -> SensorOutput:
    """Wrench (100 Hz), velocity (100 Hz) and audio (int16 [n, n_mics]) of ``obj`` under ``motion``.

    ``events``: EP begin/end events (objects with ``t_ns``, ``ep``, ``kind``: e.g.
    :class:`tactilecli.recording.types.EpEvent`); spans outside them are transit. The object must
    stand on the table at the first sample (that height is the table). Use this to add the world's
    object to a measured motion (franky-sim reports no external wrench).
    """
    model = SensorModel(obj, n_mics=n_mics, sample_rate=sample_rate, seed=seed, grasp_depth_m=grasp_depth_m,
                        mic_phase_rad=mic_phase_rad,
                        table_xy=table_xy if table_xy is not None else (float(motion.position[0, 0]),
                                                                        float(motion.position[0, 1])))
    cuts: list[tuple[int, str]] = [(0, "transit")]
    for ev in sorted(events, key=lambda e: int(e.t_ns)):
        i = int(round((int(ev.t_ns) - motion.t0_ns) / 1e6))
        i = min(max(i, 0), motion.n)
        cuts.append((i, str(ev.ep) if ev.kind == "begin" else "transit"))
    cuts.append((motion.n, "transit"))
    outs = []
    for (i0, ep), (i1, _) in zip(cuts[:-1], cuts[1:]):
        if i1 > i0:
            outs.append(model.step(motion.slice(i0, i1), ep))
    return SensorOutput(
        np.concatenate([o.stamps_ns for o in outs]), np.concatenate([o.wrench for o in outs]),
        np.concatenate([o.velocity for o in outs]), np.concatenate([o.finger_force for o in outs]),
        np.concatenate([o.audio for o in outs]), outs[0].audio_t0_ns, np.concatenate([o.wrench_k for o in outs]),
    )
