"""Safety limits of a hardware driver and the check that refuses an EP before the arm moves.

A driver configuration (JSON, or YAML read with ``yaml.safe_load``) carries a ``limits``
section::

    {"limits": {"max_joint_velocity_rad_s": 1.5,          # scalar or 7 values
                "max_joint_acceleration_rad_s2": 8.0,     # scalar or 7 values
                "max_ee_velocity_m_s": 0.5,
                "max_ee_acceleration_m_s2": 4.0,
                "max_force_n": 40.0,                      # contact force allowed during an EP
                "max_grasp_force_n": 70.0,                # gripper force
                "workspace_m": {"min": [0.25, -0.45, 0.05], "max": [0.80, 0.45, 0.80]}}}

Every limit is an upper bound on what a procedure *needs*: the check computes, from the EP's
parameters, the minimum-time rest-to-rest profile each stroke requires under the configured
velocity and acceleration limits and refuses (:class:`~tactilecli.errors.SafetyError`) a
procedure whose stroke cannot be done within its period, whose forces exceed the force limits,
or whose planned end-effector positions leave the workspace box. The driver also hands the same
limits to the robot's motion generator on connect, so the check and the motion agree.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tactilecli.errors import ConfigError, SafetyError

__all__ = [
    "FR3_JOINT_ACCELERATION_RAD_S2",
    "FR3_JOINT_LOWER_RAD",
    "FR3_JOINT_UPPER_RAD",
    "FR3_JOINT_VELOCITY_RAD_S",
    "SafetyLimits",
    "Workspace",
    "load_driver_config",
    "min_stroke_time_s",
]

#: Franka Research 3 joint limits (Franka's datasheet; the same values libfranka/franky report).
FR3_JOINT_VELOCITY_RAD_S: tuple[float, ...] = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
FR3_JOINT_ACCELERATION_RAD_S2: tuple[float, ...] = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
FR3_JOINT_LOWER_RAD: tuple[float, ...] = (-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159)
FR3_JOINT_UPPER_RAD: tuple[float, ...] = (2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159)
#: Franka Hand continuous force limit (N) and Cartesian translation limits of the FR3.
FRANKA_HAND_MAX_FORCE_N = 70.0
FR3_EE_VELOCITY_M_S = 1.7
FR3_EE_ACCELERATION_M_S2 = 13.0

_LIMIT_KEYS = {
    "max_joint_velocity_rad_s",
    "max_joint_acceleration_rad_s2",
    "max_ee_velocity_m_s",
    "max_ee_acceleration_m_s2",
    "max_force_n",
    "max_grasp_force_n",
    "workspace_m",
    "joint_margin_rad",
}


def load_driver_config(path: str | Path) -> dict[str, Any]:
    """Read a driver configuration file: ``.json``, or ``.yaml``/``.yml`` via ``yaml.safe_load``.

    Raises ConfigError naming the file when it is missing, unparsable or not a mapping.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"--driver-config {p}: no such file (expected a JSON or YAML driver configuration)")
    text = p.read_text(encoding="utf-8")
    suffix = p.suffix.lower()
    try:
        if suffix == ".json":
            doc = json.loads(text)
        elif suffix in (".yaml", ".yml"):
            import yaml

            doc = yaml.safe_load(text)
        else:
            raise ConfigError(f"--driver-config {p}: unknown suffix {suffix!r} (expected .json, .yaml or .yml)")
    except ConfigError:
        raise
    except Exception as exc:  # json.JSONDecodeError, yaml.YAMLError
        raise ConfigError(f"--driver-config {p}: cannot parse: {exc}".splitlines()[0]) from exc
    if doc is None:
        doc = {}
    if not isinstance(doc, dict):
        raise ConfigError(f"--driver-config {p}: top level is {type(doc).__name__} (expected a mapping)")
    return doc


def _vec(name: str, value: Any, n: int, *, positive: bool = True) -> tuple[float, ...]:
    if isinstance(value, bool):
        raise ConfigError(f"limits.{name}: {value!r} (expected a number or {n} numbers)")
    if isinstance(value, (int, float)):
        out = (float(value),) * n
    elif isinstance(value, (list, tuple)) and len(value) == n:
        try:
            out = tuple(float(v) for v in value)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"limits.{name}: {value!r} (expected {n} numbers)") from exc
    else:
        raise ConfigError(f"limits.{name}: {value!r} (expected a number or {n} numbers)")
    if not all(math.isfinite(v) for v in out) or (positive and not all(v > 0 for v in out)):
        raise ConfigError(f"limits.{name}: {value!r} (expected finite values > 0)")
    return out


def _scalar(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"limits.{name}: {value!r} (expected a finite number > 0)")
    return float(value)


@dataclass(frozen=True)
class Workspace:
    """An axis-aligned box in the robot base frame, metres."""

    lo: tuple[float, float, float] = (0.20, -0.50, 0.05)
    hi: tuple[float, float, float] = (0.85, 0.50, 0.85)

    def __post_init__(self) -> None:
        if any(a >= b for a, b in zip(self.lo, self.hi)):
            raise ConfigError(f"limits.workspace_m: min {list(self.lo)} not below max {list(self.hi)} on every axis")

    def contains(self, xyz: Sequence[float]) -> bool:
        return all(a <= v <= b for a, v, b in zip(self.lo, xyz, self.hi))


@dataclass(frozen=True)
class SafetyLimits:
    """Limits an EP must stay within. SI units: rad, rad/s, rad/s², m, m/s, m/s², N."""

    # joint space (7 values each)
    max_joint_velocity_rad_s: tuple[float, ...] = FR3_JOINT_VELOCITY_RAD_S
    max_joint_acceleration_rad_s2: tuple[float, ...] = FR3_JOINT_ACCELERATION_RAD_S2
    joint_margin_rad: float = 0.05
    # Cartesian
    max_ee_velocity_m_s: float = 0.8
    max_ee_acceleration_m_s2: float = 8.0
    workspace_m: Workspace = field(default_factory=Workspace)
    # forces
    max_force_n: float = 40.0
    max_grasp_force_n: float = FRANKA_HAND_MAX_FORCE_N

    def __post_init__(self) -> None:
        for name, hw in (
            ("max_joint_velocity_rad_s", FR3_JOINT_VELOCITY_RAD_S),
            ("max_joint_acceleration_rad_s2", FR3_JOINT_ACCELERATION_RAD_S2),
        ):
            vals = getattr(self, name)
            for i, (v, h) in enumerate(zip(vals, hw)):
                if v > h + 1e-9:
                    raise ConfigError(f"limits.{name}[{i}]: {v} exceeds the FR3's own limit {h}")
        if self.max_ee_velocity_m_s > FR3_EE_VELOCITY_M_S:
            raise ConfigError(
                f"limits.max_ee_velocity_m_s: {self.max_ee_velocity_m_s} exceeds the FR3's own limit {FR3_EE_VELOCITY_M_S}"
            )
        if self.max_ee_acceleration_m_s2 > FR3_EE_ACCELERATION_M_S2:
            raise ConfigError(
                f"limits.max_ee_acceleration_m_s2: {self.max_ee_acceleration_m_s2} exceeds the FR3's own "
                f"limit {FR3_EE_ACCELERATION_M_S2}"
            )
        if self.max_grasp_force_n > FRANKA_HAND_MAX_FORCE_N:
            raise ConfigError(
                f"limits.max_grasp_force_n: {self.max_grasp_force_n} exceeds the Franka Hand's continuous "
                f"force {FRANKA_HAND_MAX_FORCE_N}"
            )
        if not 0 <= self.joint_margin_rad < 0.5:
            raise ConfigError(f"limits.joint_margin_rad: {self.joint_margin_rad} (expected 0 <= margin < 0.5)")

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_config(cls, config: Mapping[str, Any] | None) -> SafetyLimits:
        """Build from a driver configuration's ``limits`` section (absent keys keep defaults)."""
        section = (config or {}).get("limits", {})
        if section is None:
            section = {}
        if not isinstance(section, Mapping):
            raise ConfigError(f"limits: {section!r} (expected a mapping)")
        unknown = sorted(set(section) - _LIMIT_KEYS)
        if unknown:
            raise ConfigError(f"limits.{unknown[0]}: unknown key (expected one of {', '.join(sorted(_LIMIT_KEYS))})")
        kw: dict[str, Any] = {}
        if "max_joint_velocity_rad_s" in section:
            kw["max_joint_velocity_rad_s"] = _vec("max_joint_velocity_rad_s", section["max_joint_velocity_rad_s"], 7)
        if "max_joint_acceleration_rad_s2" in section:
            kw["max_joint_acceleration_rad_s2"] = _vec(
                "max_joint_acceleration_rad_s2", section["max_joint_acceleration_rad_s2"], 7
            )
        for key in ("max_ee_velocity_m_s", "max_ee_acceleration_m_s2", "max_force_n", "max_grasp_force_n"):
            if key in section:
                kw[key] = _scalar(key, section[key])
        if "joint_margin_rad" in section:
            v = section["joint_margin_rad"]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"limits.joint_margin_rad: {v!r} (expected a number)")
            kw["joint_margin_rad"] = float(v)
        if "workspace_m" in section:
            ws = section["workspace_m"]
            if not isinstance(ws, Mapping) or set(ws) != {"min", "max"}:
                raise ConfigError(f"limits.workspace_m: {ws!r} (expected {{'min': [x, y, z], 'max': [x, y, z]}})")
            lo = _vec("workspace_m.min", ws["min"], 3, positive=False)
            hi = _vec("workspace_m.max", ws["max"], 3, positive=False)
            kw["workspace_m"] = Workspace(lo=lo, hi=hi)  # type: ignore[arg-type]  # _vec checked 3 values
        return cls(**kw)

    def to_dict(self) -> dict[str, Any]:
        return {
            "max_joint_velocity_rad_s": list(self.max_joint_velocity_rad_s),
            "max_joint_acceleration_rad_s2": list(self.max_joint_acceleration_rad_s2),
            "joint_margin_rad": self.joint_margin_rad,
            "max_ee_velocity_m_s": self.max_ee_velocity_m_s,
            "max_ee_acceleration_m_s2": self.max_ee_acceleration_m_s2,
            "workspace_m": {"min": list(self.workspace_m.lo), "max": list(self.workspace_m.hi)},
            "max_force_n": self.max_force_n,
            "max_grasp_force_n": self.max_grasp_force_n,
        }

    # -- checks (each raises SafetyError naming the EP, the value and the limit) -------------

    def check_joint_stroke(self, what: str, joint: int, distance_rad: float, time_s: float) -> None:
        """A rest-to-rest stroke of ``distance_rad`` on ``joint`` (0-based) within ``time_s``."""
        v = self.max_joint_velocity_rad_s[joint]
        a = self.max_joint_acceleration_rad_s2[joint]
        need = min_stroke_time_s(abs(distance_rad), v, a)
        if need > time_s + 1e-9:
            raise SafetyError(
                f"{what}: a {math.degrees(abs(distance_rad)):.1f} deg stroke of joint {joint + 1} in {time_s:.3f} s "
                f"needs at least {need:.3f} s under limits.max_joint_velocity_rad_s={v} and "
                f"limits.max_joint_acceleration_rad_s2={a}; refused before moving"
            )

    def check_cartesian_stroke(self, what: str, distance_m: float, time_s: float) -> None:
        """A rest-to-rest straight-line stroke of ``distance_m`` within ``time_s``."""
        need = min_stroke_time_s(abs(distance_m), self.max_ee_velocity_m_s, self.max_ee_acceleration_m_s2)
        if need > time_s + 1e-9:
            raise SafetyError(
                f"{what}: a {abs(distance_m) * 100:.1f} cm stroke in {time_s:.3f} s needs at least {need:.3f} s under "
                f"limits.max_ee_velocity_m_s={self.max_ee_velocity_m_s} and "
                f"limits.max_ee_acceleration_m_s2={self.max_ee_acceleration_m_s2}; refused before moving"
            )

    def check_joints(self, what: str, q: Sequence[float]) -> None:
        """Joint positions inside the FR3 range shrunk by ``joint_margin_rad``."""
        m = self.joint_margin_rad
        for i, v in enumerate(q):
            lo, hi = FR3_JOINT_LOWER_RAD[i] + m, FR3_JOINT_UPPER_RAD[i] - m
            if not lo <= v <= hi:
                raise SafetyError(
                    f"{what}: joint {i + 1} would reach {v:.3f} rad, outside [{lo:.3f}, {hi:.3f}] "
                    f"(FR3 range less limits.joint_margin_rad={m}); refused before moving"
                )

    def check_workspace(self, what: str, xyz: Sequence[float]) -> None:
        if not self.workspace_m.contains(xyz):
            p = ", ".join(f"{v:.3f}" for v in xyz)
            raise SafetyError(
                f"{what}: end effector would reach ({p}) m, outside limits.workspace_m "
                f"min {list(self.workspace_m.lo)} max {list(self.workspace_m.hi)}; refused before moving"
            )

    def check_force(self, what: str, name: str, force_n: float, *, grasp: bool = False) -> None:
        limit = self.max_grasp_force_n if grasp else self.max_force_n
        key = "max_grasp_force_n" if grasp else "max_force_n"
        if not math.isfinite(force_n) or force_n < 0 or force_n > limit:
            raise SafetyError(f"{what}: {name}={force_n} N exceeds limits.{key}={limit}; refused before moving")


def min_stroke_time_s(distance: float, v_max: float, a_max: float) -> float:
    """Minimum time of a rest-to-rest move over ``distance`` under velocity and acceleration caps.

    Triangular profile when the peak velocity stays below ``v_max`` (``2 sqrt(d/a)``), else
    trapezoidal (``d/v + v/a``). Jerk limits only lengthen it; the motion generator handles them.
    """
    if distance <= 0:
        return 0.0
    if distance <= v_max * v_max / a_max:
        return 2.0 * math.sqrt(distance / a_max)
    return distance / v_max + v_max / a_max


def joint_array(q: Sequence[float]) -> np.ndarray:
    """Seven joint positions as float64 [shape=(7,)]; raises ConfigError otherwise."""
    arr = np.asarray(q, dtype=np.float64)
    if arr.shape != (7,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"joint configuration {list(q)!r} (expected 7 finite angles in rad)")
    return arr
