"""Suite-wide settings: offline model loading, offscreen rendering, hypothesis profiles."""

from __future__ import annotations

import os
import shutil

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
# pytest-xdist already runs one worker per core: a worker that also starts one busy-waiting
# OpenMP / BLAS thread per core oversubscribes the machine (tests that need threads set them).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from hypothesis import HealthCheck, settings  # noqa: E402

# The machine is shared and noisy: no per-example deadlines, reproducible draws.
settings.register_profile(
    "tactilecli",
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.load_profile("tactilecli")

IN_CI = os.environ.get("CI", "").lower() in {"1", "true", "yes"}


def require_system(what: str, available: bool, hint: str) -> None:
    """Skip with a visible reason where a system package is absent; fail where CI=true."""
    if available:
        return
    message = f"{what} is not available ({hint})"
    if IN_CI:
        pytest.fail(f"{message}; CI=true, so this is a failure: .ci/run must install it")
    pytest.skip(message)


def has_executable(name: str) -> bool:
    return shutil.which(name) is not None
