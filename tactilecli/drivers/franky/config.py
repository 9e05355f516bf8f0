"""The franky driver's configuration: connection, collision behaviour, stations, limits.

A driver configuration is a mapping (JSON or YAML file, see
:func:`tactilecli.drivers.safety.load_driver_config`); every key is optional::

    {"realtime": "enforce",                  # enforce | ignore | if_available (libfranka)
     "relative_dynamics_factor": 0.3,        # scales station moves (EPs run at their own period)
     "collision": {"torque_nm": 30.0,        # scalar or 7 values: reflex thresholds
                   "force_n": 40.0},         # scalar or 6 values (default: limits.max_force_n)
     "gripper": true,                        # a Franka Hand is attached
     "publish_hz": 100,
     "grasp": {"width_m": 0.05, "tolerance_m": 0.05,   # expected object width and slack
               "force_n": 20.0, "speed_m_s": 0.05, "open_width_m": 0.08},
     "stations": {"table":   {"xyz": [0.55, 0.0, 0.30]},   # object resting on the table
                  "ceramic": {"xyz": [0.45, 0.20, 0.32]},  # object resting on the ceramic tile
                  "home":    {"q": [0, 0, 0, -1.57, 0, 1.57, 0.785]}},
     "limits": {...},                        # tactilecli.drivers.safety.SafetyLimits
     "strict_eps": false}                    # true: refuse an EP beyond the limits (capture --strict-eps)
                                             # false: run its nearest feasible setting (plans.py)

Station positions are the end effector (hand TCP) in the robot base frame when the held
object's bottom touches that station's surface; the schedule's ``height_m`` is added along z.
A Cartesian station keeps the tool orientation the arm had on connect.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from tactilecli.drivers.safety import SafetyLimits, joint_array
from tactilecli.errors import ConfigError

__all__ = ["DEFAULT_STATIONS", "FrankyConfig", "GraspConfig", "Station"]

_KEYS = {
    "grasp", "realtime", "relative_dynamics_factor", "collision", "gripper", "publish_hz", "stations", "limits",
    "world", "audio", "strict_eps",
    "object", "seed", "placement",  # added by the driver registry (the capture's --object, --seed)
}


@dataclass(frozen=True)
class Station:
    """A named place: joint angles ``q`` (rad, 7) or an end-effector position ``xyz`` (m)."""

    name: str
    q: tuple[float, ...] | None = None
    xyz: tuple[float, float, float] | None = None

    @classmethod
    def parse(cls, name: str, spec: Any) -> Station:
        if not isinstance(spec, Mapping) or len(spec) != 1 or not ({"q", "xyz"} & set(spec)):
            raise ConfigError(f"stations.{name}: {spec!r} (expected {{'q': [7 angles]}} or {{'xyz': [x, y, z]}})")
        if "q" in spec:
            try:
                q = tuple(float(v) for v in joint_array(spec["q"]))
            except (ConfigError, TypeError, ValueError) as exc:
                raise ConfigError(f"stations.{name}.q: {spec['q']!r} (expected 7 finite angles in rad)") from exc
            return cls(name, q=q)
        xyz = spec["xyz"]
        if not isinstance(xyz, (list, tuple)) or len(xyz) != 3:
            raise ConfigError(f"stations.{name}.xyz: {xyz!r} (expected [x, y, z] in m)")
        try:
            vals = tuple(float(v) for v in xyz)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"stations.{name}.xyz: {xyz!r} (expected [x, y, z] in m)") from exc
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"stations.{name}.xyz: {xyz!r} (expected finite values)")
        return cls(name, xyz=vals)  # type: ignore[arg-type]  # three values, checked above


#: Stations that suit the FR3 in franky-sim's start pose (end effector at about (0.55, 0, 0.52)).
DEFAULT_STATIONS: dict[str, Station] = {
    "home": Station("home", q=(0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785)),
    "table": Station("table", xyz=(0.55, 0.0, 0.30)),
    "ceramic": Station("ceramic", xyz=(0.45, 0.20, 0.32)),
}


@dataclass(frozen=True)
class GraspConfig:
    """How the hand closes on the object (m, N, m/s)."""

    width_m: float = 0.05
    tolerance_m: float = 0.05
    force_n: float = 20.0
    speed_m_s: float = 0.05
    open_width_m: float = 0.08

    @classmethod
    def parse(cls, spec: Any) -> GraspConfig:
        if not isinstance(spec, Mapping):
            raise ConfigError(f"grasp: {spec!r} (expected a mapping)")
        names = {"width_m", "tolerance_m", "force_n", "speed_m_s", "open_width_m"}
        bad = sorted(set(spec) - names)
        if bad:
            raise ConfigError(f"grasp.{bad[0]}: unknown key (expected one of {', '.join(sorted(names))})")
        kw = {}
        for k, v in spec.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ConfigError(f"grasp.{k}: {v!r} (expected a number >= 0)")
            kw[k] = float(v)
        out = cls(**kw)
        if not 0 < out.open_width_m <= 0.08 or out.width_m > out.open_width_m:
            raise ConfigError(f"grasp: width_m={out.width_m}, open_width_m={out.open_width_m} (expected width_m <= open_width_m <= 0.08)")
        if not 0 < out.speed_m_s <= 0.1:
            raise ConfigError(f"grasp.speed_m_s: {out.speed_m_s} (expected 0 < speed <= 0.1, the Franka Hand's range)")
        return out


def _thresholds(name: str, value: Any, n: int) -> tuple[float, ...]:
    if isinstance(value, bool):
        raise ConfigError(f"collision.{name}: {value!r} (expected a number or {n} numbers)")
    if isinstance(value, (int, float)):
        vals: tuple[float, ...] = (float(value),) * n
    elif isinstance(value, (list, tuple)) and len(value) == n and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        vals = tuple(float(v) for v in value)
    else:
        raise ConfigError(f"collision.{name}: {value!r} (expected a number or {n} numbers)")
    if not all(math.isfinite(v) and v > 0 for v in vals):
        raise ConfigError(f"collision.{name}: {value!r} (expected values > 0)")
    return vals


@dataclass(frozen=True)
class FrankyConfig:
    """Validated franky driver configuration (see the module docstring for the file layout)."""

    realtime: str | None = None  # None: ignore on loopback (franky-sim), enforce otherwise
    relative_dynamics_factor: float = 0.3
    collision_torque_nm: tuple[float, ...] = (30.0,) * 7
    collision_force_n: tuple[float, ...] | None = None  # None: limits.max_force_n on every axis
    gripper: bool = True
    grasp: GraspConfig = field(default_factory=lambda: GraspConfig())
    publish_hz: float = 100.0
    stations: dict[str, Station] = field(default_factory=lambda: dict(DEFAULT_STATIONS))
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    strict_eps: bool = False  # refuse EPs beyond the limits instead of running the nearest feasible setting
    extra: dict[str, Any] = field(default_factory=dict)  # "world", "audio": read by their owners

    def __post_init__(self) -> None:
        if self.realtime not in (None, "enforce", "ignore", "if_available"):
            raise ConfigError(f"realtime: {self.realtime!r} (expected enforce, ignore or if_available)")
        if not 0.01 <= self.relative_dynamics_factor <= 1.0:
            raise ConfigError(f"relative_dynamics_factor: {self.relative_dynamics_factor} (expected 0.01 .. 1.0)")
        if not 1.0 <= self.publish_hz <= 1000.0:
            raise ConfigError(f"publish_hz: {self.publish_hz} (expected 1 .. 1000)")
        for name in ("table", "ceramic"):
            if name not in self.stations:
                raise ConfigError(f"stations.{name}: missing (the schedule's transits need table and ceramic)")

    @property
    def force_thresholds(self) -> tuple[float, ...]:
        return self.collision_force_n or (self.limits.max_force_n,) * 6

    @classmethod
    def from_dict(cls, config: Mapping[str, Any] | None) -> FrankyConfig:
        """Validate a configuration mapping; ConfigError names the bad key and value."""
        cfg = dict(config or {})
        unknown = sorted(set(cfg) - _KEYS)
        if unknown:
            raise ConfigError(f"driver config key {unknown[0]!r}: unknown (expected one of {', '.join(sorted(_KEYS))})")
        kw: dict[str, Any] = {"limits": SafetyLimits.from_config(cfg)}
        if "realtime" in cfg:
            kw["realtime"] = cfg["realtime"]
        if "relative_dynamics_factor" in cfg:
            v = cfg["relative_dynamics_factor"]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"relative_dynamics_factor: {v!r} (expected a number in 0.01 .. 1.0)")
            kw["relative_dynamics_factor"] = float(v)
        if "publish_hz" in cfg:
            v = cfg["publish_hz"]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"publish_hz: {v!r} (expected a number)")
            kw["publish_hz"] = float(v)
        if "grasp" in cfg:
            kw["grasp"] = GraspConfig.parse(cfg["grasp"])
        if "strict_eps" in cfg:
            if not isinstance(cfg["strict_eps"], bool):
                raise ConfigError(f"strict_eps: {cfg['strict_eps']!r} (expected true or false)")
            kw["strict_eps"] = cfg["strict_eps"]
        if "gripper" in cfg:
            if not isinstance(cfg["gripper"], bool):
                raise ConfigError(f"gripper: {cfg['gripper']!r} (expected true or false)")
            kw["gripper"] = cfg["gripper"]
        coll = cfg.get("collision", {}) or {}
        if not isinstance(coll, Mapping) or set(coll) - {"torque_nm", "force_n"}:
            raise ConfigError(f"collision: {coll!r} (expected a mapping with torque_nm and/or force_n)")
        if "torque_nm" in coll:
            kw["collision_torque_nm"] = _thresholds("torque_nm", coll["torque_nm"], 7)
        if "force_n" in coll:
            kw["collision_force_n"] = _thresholds("force_n", coll["force_n"], 6)
        stations = dict(DEFAULT_STATIONS)
        spec = cfg.get("stations", {}) or {}
        if not isinstance(spec, Mapping):
            raise ConfigError(f"stations: {spec!r} (expected a mapping of name -> {{q|xyz}})")
        for name, s in spec.items():
            stations[str(name)] = Station.parse(str(name), s)
        kw["stations"] = stations
        kw["extra"] = {k: cfg[k] for k in ("world", "audio", "object", "seed", "placement") if k in cfg}
        out = cls(**kw)
        for name, st in out.stations.items():
            if st.xyz is not None:
                out.limits.check_workspace(f"stations.{name}", st.xyz)
            if st.q is not None:
                out.limits.check_joints(f"stations.{name}", st.q)
        out.limits.check_force("grasp", "force_n", out.grasp.force_n, grasp=True)
        if max(out.force_thresholds) > out.limits.max_force_n:
            raise ConfigError(
                f"collision.force_n: {list(out.force_thresholds)} above limits.max_force_n={out.limits.max_force_n}"
            )
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "realtime": self.realtime,
            "relative_dynamics_factor": self.relative_dynamics_factor,
            "collision": {"torque_nm": list(self.collision_torque_nm), "force_n": list(self.force_thresholds)},
            "gripper": self.gripper,
            "grasp": dataclasses.asdict(self.grasp),
            "publish_hz": self.publish_hz,
            "stations": {
                n: ({"q": list(s.q)} if s.q is not None else {"xyz": list(s.xyz or ())}) for n, s in self.stations.items()
            },
            "limits": self.limits.to_dict(),
            "strict_eps": self.strict_eps,
        }
