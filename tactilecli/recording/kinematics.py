"""Franka Emika Panda / FR3 kinematics: forward kinematics and the geometric Jacobian.

Standard Panda parameters in Craig's (modified) DH convention, as Franka documents them
(https://frankaemika.github.io/docs/control_parameters.html): each link transform is
``RotX(alpha) TransX(a) RotZ(theta) TransZ(d)``. After joint 7 comes the flange
(``d = 0.107`` m) and then the tool centre point, by default the Franka Hand TCP
(``d = 0.1034`` m, rotated -pi/4 about z). The FR3 shares these parameters.

All functions are vectorised: q has shape (..., 7) [rad]; results keep the leading shape.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PANDA_DH", "ee_velocity", "forward_kinematics", "jacobian"]

#: (a [m], d [m], alpha [rad]) per joint, modified DH.
PANDA_DH: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
)
FLANGE_D = 0.107
HAND_TCP_D = 0.1034


def _link(a: float, d: float, alpha: float, theta: np.ndarray) -> np.ndarray:
    """Modified-DH link transforms [shape=(..., 4, 4)]."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0] = ct
    T[..., 0, 1] = -st
    T[..., 0, 3] = a
    T[..., 1, 0] = st * ca
    T[..., 1, 1] = ct * ca
    T[..., 1, 2] = -sa
    T[..., 1, 3] = -sa * d
    T[..., 2, 0] = st * sa
    T[..., 2, 1] = ct * sa
    T[..., 2, 2] = ca
    T[..., 2, 3] = ca * d
    T[..., 3, 3] = 1.0
    return T


def _tool(tcp_d: float, shape: tuple[int, ...]) -> np.ndarray:
    # Flange then TCP: translate along z by flange + tcp offset; the hand's -pi/4 yaw.
    c, s = np.cos(-np.pi / 4), np.sin(-np.pi / 4)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[2, 3] = FLANGE_D + tcp_d
    return np.broadcast_to(T, shape + (4, 4))


def _frames(q: np.ndarray, tcp_d: float) -> tuple[list[np.ndarray], np.ndarray]:
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1] != 7:
        raise ValueError(f"joint positions: expected shape (..., 7), got {q.shape}")
    lead = q.shape[:-1]
    T = np.broadcast_to(np.eye(4), lead + (4, 4)).copy()
    frames = []
    for i, (a, d, alpha) in enumerate(PANDA_DH):
        T = T @ _link(a, d, alpha, q[..., i])
        frames.append(T)
    return frames, T @ _tool(tcp_d, lead)


def forward_kinematics(q: np.ndarray, *, tcp_d: float = HAND_TCP_D) -> np.ndarray:
    """Base-to-TCP transform [shape=(..., 4, 4)] for joint positions q [rad, shape=(..., 7)]."""
    return _frames(q, tcp_d)[1]


def jacobian(q: np.ndarray, *, tcp_d: float = HAND_TCP_D) -> np.ndarray:
    """Geometric Jacobian of the TCP in the base frame [shape=(..., 6, 7)]: rows vx vy vz wx wy wz."""
    frames, tcp = _frames(q, tcp_d)
    p_ee = tcp[..., :3, 3]
    cols = []
    for T in frames:
        z = T[..., :3, 2]
        p = T[..., :3, 3]
        cols.append(np.concatenate([np.cross(z, p_ee - p), z], axis=-1))
    return np.stack(cols, axis=-1)


def ee_velocity(q: np.ndarray, dq: np.ndarray, *, tcp_d: float = HAND_TCP_D) -> np.ndarray:
    """TCP twist in the base frame [shape=(..., 6)] (m/s, rad/s) from q [rad] and dq [rad/s]."""
    J = jacobian(q, tcp_d=tcp_d)
    return np.einsum("...ij,...j->...i", J, np.asarray(dq, dtype=np.float64))
