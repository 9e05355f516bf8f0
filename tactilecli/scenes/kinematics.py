"""Kinematics of the scene's FR3: the tool centre point pose from joint positions, and back.

``tcp_features(qpos)`` gives what the ``--obs state`` policy reads beside the joints: the TCP
position (3, m, base frame) and the first two columns of its rotation matrix (6; a continuous
rotation representation, Zhou et al. 2019). ``rotation_from_columns`` turns those two columns
back into a rotation matrix, and ``tcp_ik(pos, rot, seed)`` solves the joints for a TCP pose
(what a policy with ``model.tcp_action`` executes). The model is the scene's own FR3 (same
``tcp`` site), built once per process without furniture or objects. ``dls_ik`` is the one
damped-least-squares solver: the scene's expert (:meth:`SceneSim.solve_ik`) uses it too.
"""

from __future__ import annotations

import functools
import threading

import mujoco
import numpy as np

from tactilecli.errors import ConfigError
from tactilecli.scenes.build import build_scene_xml

__all__ = ["TCP_FEATURES", "dls_ik", "rotation_from_columns", "tcp_features", "tcp_ik"]

#: Width of :func:`tcp_features` rows: xyz + two rotation columns.
TCP_FEATURES = 9


@functools.lru_cache(maxsize=1)
def _arm() -> tuple[mujoco.MjModel, np.ndarray, int]:
    model = mujoco.MjModel.from_xml_string(build_scene_xml([], image_size=(16, 16), furniture=()).xml)
    adr = np.array([model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"fr3_joint{i}")]
                    for i in range(1, 8)])
    return model, adr, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")


@functools.lru_cache(maxsize=1)
def _arm_dofs() -> tuple[np.ndarray, np.ndarray]:
    """The arm's velocity addresses (7,) and joint ranges (7, 2) in the FK model."""
    model, _, _ = _arm()
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"fr3_joint{i}") for i in range(1, 8)]
    return np.array([model.jnt_dofadr[j] for j in ids]), np.asarray(model.jnt_range[ids], dtype=float)


def dls_ik(model: mujoco.MjModel, data: mujoco.MjData, qadr: np.ndarray, vadr: np.ndarray, site: int,
           jnt_range: np.ndarray, pos: np.ndarray, rot: np.ndarray, q0: np.ndarray, rest: np.ndarray, *,
           iters: int) -> tuple[np.ndarray, float]:
    """Damped least squares for the joints (7,) that put ``site`` at ``pos`` (3,) with orientation
    ``rot`` (3, 3), from ``q0``, pulled towards ``rest`` in the damped null space. ``data`` is a
    scratch MjData whose other joints stay as they are. Returns (q, error) with error = position
    error [m] + 0.05 m/rad x orientation error; it stops below 0.5 mm."""
    q = np.asarray(q0, dtype=float).copy()
    rest_q = np.asarray(rest, dtype=float)
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    err_p = np.inf
    lo, hi = jnt_range[:, 0] + 1e-3, jnt_range[:, 1] - 1e-3
    for _ in range(iters):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        cur_p = data.site_xpos[site]
        cur_r = data.site_xmat[site].reshape(3, 3)
        e_p = pos - cur_p
        e_r = 0.5 * np.cross(cur_r.T, rot.T).sum(axis=0)
        err_p = float(np.linalg.norm(e_p)) + 0.05 * float(np.linalg.norm(e_r))
        if err_p < 5e-4:
            break
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        jac = np.vstack([jacp[:, vadr], jacr[:, vadr]])
        err = np.concatenate([e_p, e_r])
        inv = np.linalg.solve(jac @ jac.T + 0.0025 * np.eye(6), np.column_stack([err, jac]))
        dq = jac.T @ inv[:, 0]
        null = np.eye(7) - jac.T @ inv[:, 1:]
        dq += null @ (0.05 * (rest_q - q))
        q = np.clip(q + np.clip(dq, -0.3, 0.3), lo, hi)
    return q, err_p


def rotation_from_columns(cols: np.ndarray) -> np.ndarray:
    """(3, 3) rotation from the first two columns (6,) as :func:`tcp_features` writes them
    (x then y), made orthonormal by Gram-Schmidt (a predicted pair is not exactly)."""
    c = np.asarray(cols, dtype=float).reshape(2, 3)
    x = c[0] / max(float(np.linalg.norm(c[0])), 1e-9)
    y = c[1] - float(x @ c[1]) * x
    y = y / max(float(np.linalg.norm(y)), 1e-9)
    return np.column_stack([x, y, np.cross(x, y)])


def tcp_ik(pos: np.ndarray, rot: np.ndarray, seed: np.ndarray, *, iters: int = 30) -> tuple[np.ndarray, float]:
    """Joints (7,) rad for the TCP at ``pos`` (3,, m, base frame) with orientation ``rot`` (3, 3),
    from ``seed`` (7,), which is also the null-space target (the posture stays in the seed's
    family). Returns (q, error) as :func:`dls_ik`."""
    model, adr, site = _arm()
    vadr, rng = _arm_dofs()
    seed = np.asarray(seed, dtype=float)[:7]
    return dls_ik(model, _data(model), adr, vadr, site, rng, np.asarray(pos, dtype=float),
                  np.asarray(rot, dtype=float), seed, seed, iters=iters)


_local = threading.local()  # one MjData per thread: making one costs more than the kinematics


def _data(model: mujoco.MjModel) -> mujoco.MjData:
    data = getattr(_local, "data", None)
    if data is None:
        data = _local.data = mujoco.MjData(model)
    return data


def tcp_features(qpos: np.ndarray) -> np.ndarray:
    """float32 (N, 9) TCP position + rotation columns x, y for joint rows ``qpos`` (N, >= 7) rad."""
    q = np.asarray(qpos, dtype=np.float64)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[1] < 7:
        raise ConfigError(f"joint positions of shape {q.shape}: expected (N, 7) or (N, 8) (joints, gripper)")
    model, adr, site = _arm()
    data = _data(model)
    out = np.empty((q.shape[0], TCP_FEATURES), np.float32)
    for k in range(q.shape[0]):
        data.qpos[adr] = q[k, :7]
        mujoco.mj_kinematics(model, data)
        rot = data.site_xmat[site].reshape(3, 3)
        out[k, :3] = data.site_xpos[site]
        out[k, 3:6] = rot[:, 0]
        out[k, 6:9] = rot[:, 1]
    return out
