"""Forward kinematics of the scene's FR3: the tool centre point pose from joint positions.

``tcp_features(qpos)`` gives what the ``--obs state`` policy reads beside the joints: the TCP
position (3, m, base frame) and the first two columns of its rotation matrix (6; a continuous
rotation representation, Zhou et al. 2019). The model is the scene's own FR3 (same ``tcp``
site), built once per process without furniture or objects.
"""

from __future__ import annotations

import functools
import threading

import mujoco
import numpy as np

from tactilecli.errors import ConfigError
from tactilecli.scenes.build import build_scene_xml

__all__ = ["TCP_FEATURES", "tcp_features"]

#: Width of :func:`tcp_features` rows: xyz + two rotation columns.
TCP_FEATURES = 9


@functools.lru_cache(maxsize=1)
def _arm() -> tuple[mujoco.MjModel, np.ndarray, int]:
    model = mujoco.MjModel.from_xml_string(build_scene_xml([], image_size=(16, 16), furniture=()).xml)
    adr = np.array([model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"fr3_joint{i}")]
                    for i in range(1, 8)])
    return model, adr, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")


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
