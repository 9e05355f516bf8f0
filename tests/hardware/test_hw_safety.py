"""Safety limits and EP plans: every refusal happens before anything moves (no robot needed)."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tactilecli.drivers.base import Procedure
from tactilecli.drivers.franky.config import FrankyConfig
from tactilecli.drivers.franky.plans import CartesianPath, Hold, JointSweep, MoveTo, check_plan, plan_procedure
from tactilecli.drivers.safety import SafetyLimits, load_driver_config, min_stroke_time_s
from tactilecli.drivers.schedule import make_schedule
from tactilecli.errors import ConfigError, SafetyError

STATIONS = {"table": (0.55, 0.0, 0.30), "ceramic": (0.45, 0.20, 0.32), "home": None}
Q_HOME = [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785]


def _check(proc: Procedure, limits: SafetyLimits | None = None, xyz=(0.55, 0.0, 0.5), q=Q_HOME):
    return check_plan(proc, plan_procedure(proc), limits or SafetyLimits(), q_now=q, station_xyz=STATIONS, xyz_now=xyz)


def test_min_stroke_time_triangular_and_trapezoidal() -> None:
    # triangular: d=0.1 < v^2/a=0.25 -> 2 sqrt(d/a)
    assert min_stroke_time_s(0.1, 1.0, 4.0) == pytest.approx(2 * math.sqrt(0.1 / 4.0))
    # trapezoidal: d=1 > 0.25 -> d/v + v/a
    assert min_stroke_time_s(1.0, 1.0, 4.0) == pytest.approx(1.25)
    assert min_stroke_time_s(0.0, 1.0, 4.0) == 0.0


@given(d=st.floats(1e-4, 3.0), v=st.floats(0.05, 3.0), a=st.floats(0.5, 30.0))
@settings(max_examples=200, deadline=None)
def test_min_stroke_time_is_continuous_and_feasible(d: float, v: float, a: float) -> None:
    t = min_stroke_time_s(d, v, a)
    # the profile covers d without exceeding v: average speed below v, and monotone in d
    assert d / t <= v + 1e-9
    assert min_stroke_time_s(d * 1.01, v, a) >= t


def test_paper_swing_passes_default_limits() -> None:
    _check(Procedure("swing", 1, {"amplitude_deg": 28.0, "period_s": 0.8, "repetitions": 3}))


def test_fast_shake_is_refused_before_moving() -> None:
    proc = Procedure("shake", 2, {"amplitude_deg": 30.0, "period_s": 0.35, "repetitions": 5})
    with pytest.raises(SafetyError, match=r"procedure 2 \(shake\).*joint 6.*max_joint_acceleration_rad_s2=20.0"):
        _check(proc)


def test_tight_velocity_limit_refuses_swing() -> None:
    limits = SafetyLimits.from_config({"limits": {"max_joint_velocity_rad_s": 0.5}})
    with pytest.raises(SafetyError, match="max_joint_velocity_rad_s=0.5"):
        _check(Procedure("swing", 0, {"amplitude_deg": 24.0, "period_s": 0.9, "repetitions": 3}), limits)


def test_fast_tap_refused_by_cartesian_limit() -> None:
    limits = SafetyLimits.from_config({"limits": {"max_ee_acceleration_m_s2": 0.5}})
    with pytest.raises(SafetyError, match=r"tap_cavity.*cm stroke.*max_ee_acceleration_m_s2=0.5"):
        _check(Procedure("tap_cavity", 3, {"lift_m": 0.033, "period_s": 0.2, "repetitions": 5}), limits)


def test_grasp_force_limit() -> None:
    limits = SafetyLimits.from_config({"limits": {"max_grasp_force_n": 5.0}})
    with pytest.raises(SafetyError, match=r"grasp_force_n=20.0 N exceeds limits.max_grasp_force_n=5.0"):
        _check(Procedure("squeeze", 4, {"grasp_force_n": 20.0, "period_s": 3.0, "repetitions": 3}), limits)


def test_workspace_refuses_station_outside_box() -> None:
    limits = SafetyLimits.from_config({"limits": {"workspace_m": {"min": [0.2, -0.5, 0.35], "max": [0.8, 0.5, 0.8]}}})
    proc = Procedure("transit", 5, {"motion": "move", "to": "table", "height_m": 0.0, "duration_s": 1.0})
    with pytest.raises(SafetyError, match=r"move to table.*outside limits.workspace_m"):
        _check(proc, limits)


def test_joint_range_refuses_sweep_near_limit() -> None:
    q = list(Q_HOME)
    q[5] = 4.40  # joint 6 near its upper limit 4.5169
    with pytest.raises(SafetyError, match=r"joint 6 would reach"):
        _check(Procedure("shake", 0, {"amplitude_deg": 20.0, "period_s": 1.0, "repetitions": 3}), q=q)


def test_whole_paper_schedule_without_shake_passes_in_order() -> None:
    sched = make_schedule(3, eps="swing,tap_table,tap_cavity,squeeze,slide")
    xyz = (0.55, 0.0, 0.30)
    for proc in sched:
        xyz = _check(proc, xyz=xyz)
    assert xyz == pytest.approx((0.55, 0.0, 0.45))  # retreat: carry height over the table


def test_plans_follow_schedule_timing() -> None:
    sweep = plan_procedure(Procedure("swing", 0, {"amplitude_deg": 20.0, "period_s": 1.0, "repetitions": 3, "duration_s": 3.0}))
    assert isinstance(sweep[0], JointSweep) and isinstance(sweep[1], Hold)
    wps = sweep[0].waypoints()
    assert sum(t for _, t in wps) == pytest.approx(3.5)  # 3 cycles + entry/exit half strokes
    assert max(o for o, _ in wps) == pytest.approx(math.radians(10.0)) and wps[-1][0] == 0.0
    tap = plan_procedure(Procedure("tap_table", 1, {"lift_m": 0.02, "period_s": 0.5, "repetitions": 4}))
    assert isinstance(tap[0], CartesianPath)
    assert len(tap[0].waypoints) == 8 and min(o[2] for o, _ in tap[0].waypoints) == pytest.approx(-0.022)
    approach = plan_procedure(Procedure("transit", 2, {"motion": "approach", "to": "table", "height_m": 0.0, "gripper": "open", "duration_s": 1.0}))
    assert isinstance(approach[1], MoveTo) and approach[1].via_hover


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"amplitude_deg": "big"}, r"amplitude_deg: 'big' \(expected a finite number\)"),
        ({"repetitions": 2.5}, r"repetitions: 2.5 \(expected a whole number\)"),
        ({"period_s": 0.0}, r"period_s: 0.0 \(expected 0.05 <= value"),
    ],
)
def test_bad_ep_parameters(params: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        plan_procedure(Procedure("swing", 7, params))


def test_unknown_ep_and_transit_motion() -> None:
    with pytest.raises(ConfigError, match=r"ep 'juggle'"):
        plan_procedure(Procedure("juggle", 0, {}))
    with pytest.raises(ConfigError, match=r"motion='fly'"):
        plan_procedure(Procedure("transit", 0, {"motion": "fly", "duration_s": 1}))
    with pytest.raises(ConfigError, match=r"'to' missing"):
        plan_procedure(Procedure("transit", 0, {"motion": "move", "duration_s": 1}))
    with pytest.raises(ConfigError, match=r"station 'shelf' is not configured"):
        _check(Procedure("transit", 0, {"motion": "move", "to": "shelf", "duration_s": 1}))


# -- configuration files -------------------------------------------------------------------


def test_load_yaml_and_json_round_trip(tmp_path) -> None:
    y = tmp_path / "robot.yaml"
    y.write_text("limits:\n  max_ee_velocity_m_s: 0.3\nstations:\n  table: {xyz: [0.5, 0.0, 0.25]}\n")
    cfg = FrankyConfig.from_dict(load_driver_config(y))
    assert cfg.limits.max_ee_velocity_m_s == 0.3 and cfg.stations["table"].xyz == (0.5, 0.0, 0.25)
    j = tmp_path / "robot.json"
    j.write_text(json.dumps(cfg.to_dict() | {"realtime": "ignore"}))
    again = FrankyConfig.from_dict(load_driver_config(j))
    assert again.to_dict() == cfg.to_dict() | {"realtime": "ignore"}


def test_yaml_with_python_tags_is_refused(tmp_path) -> None:
    p = tmp_path / "evil.yaml"
    p.write_text("limits: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ConfigError, match=r"evil.yaml: cannot parse"):
        load_driver_config(p)


@pytest.mark.parametrize(
    ("text", "suffix", "message"),
    [
        ("[1, 2]", ".json", r"top level is list \(expected a mapping\)"),
        ("{", ".json", r"cannot parse"),
        ("a: 1", ".toml", r"unknown suffix '.toml'"),
    ],
)
def test_bad_config_files(tmp_path, text: str, suffix: str, message: str) -> None:
    p = tmp_path / f"cfg{suffix}"
    p.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_driver_config(p)


def test_missing_config_file(tmp_path) -> None:
    with pytest.raises(ConfigError, match=r"no such file"):
        load_driver_config(tmp_path / "nope.yaml")


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"limits": {"max_joint_velocity_rad_s": 5.0}}, r"max_joint_velocity_rad_s\[0\]: 5.0 exceeds the FR3's own limit"),
        ({"limits": {"max_joint_velocity_rad_s": [1, 2]}}, r"expected a number or 7 numbers"),
        ({"limits": {"max_force_n": -1}}, r"max_force_n: -1 \(expected a finite number > 0\)"),
        ({"limits": {"speed": 1}}, r"limits.speed: unknown key"),
        ({"limits": {"workspace_m": {"min": [0, 0, 1], "max": [1, 1, 0.5]}}}, r"min .* not below max"),
        ({"stations": {"table": {"xyz": [0.5, 0]}}}, r"stations.table.xyz"),
        ({"stations": {"table": {"xyz": [3.0, 0, 0.3]}}}, r"stations.table: end effector would reach"),
        ({"collision": {"force_n": 80}}, r"collision.force_n: .* above limits.max_force_n=40.0"),
        ({"relative_dynamics_factor": 2}, r"relative_dynamics_factor: 2.0"),
        ({"realtime": "maybe"}, r"realtime: 'maybe'"),
        ({"grasp": {"speed_m_s": 1.0}}, r"grasp.speed_m_s: 1.0"),
        ({"robot": {}}, r"driver config key 'robot': unknown"),
    ],
)
def test_bad_driver_configs(config: dict, message: str) -> None:
    with pytest.raises((ConfigError, SafetyError), match=message):
        FrankyConfig.from_dict(config)
