"""Panda kinematics: the geometric Jacobian against finite differences of forward kinematics."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from tactilecli.recording.kinematics import ee_velocity, forward_kinematics, jacobian

LIMITS = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])


def test_known_poses() -> None:
    flange0 = forward_kinematics(np.zeros(7), tcp_d=0.0)
    np.testing.assert_allclose(flange0[:3, 3], [0.088, 0.0, 0.926], atol=1e-12)
    ready = forward_kinematics(np.array([0, -np.pi / 4, 0, -3 * np.pi / 4, 0, np.pi / 2, np.pi / 4]))
    np.testing.assert_allclose(ready[:3, 3], [0.30689, 0.0, 0.48688], atol=1e-4)
    np.testing.assert_allclose(ready[:3, :3] @ ready[:3, :3].T, np.eye(3), atol=1e-12)


def _skew_to_vec(m: np.ndarray) -> np.ndarray:
    return np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]) / 2


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.float64, 7, elements=st.floats(-2.8, 2.8)),
    arrays(np.float64, 7, elements=st.floats(-1.0, 1.0)),
)
def test_jacobian_matches_finite_differences(q: np.ndarray, dq: np.ndarray) -> None:
    h = 1e-6
    Tp, Tm = forward_kinematics(q + h * dq), forward_kinematics(q - h * dq)
    v_fd = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
    R = forward_kinematics(q)[:3, :3]
    w_fd = _skew_to_vec(((Tp[:3, :3] - Tm[:3, :3]) / (2 * h)) @ R.T)
    twist = jacobian(q) @ dq
    np.testing.assert_allclose(twist[:3], v_fd, atol=1e-7)
    np.testing.assert_allclose(twist[3:], w_fd, atol=1e-7)


def test_vectorised_over_samples() -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (5, 7))
    dq = rng.uniform(-1, 1, (5, 7))
    batch = ee_velocity(q, dq)
    assert batch.shape == (5, 6)
    for i in range(5):
        np.testing.assert_allclose(batch[i], jacobian(q[i]) @ dq[i], atol=1e-14)
