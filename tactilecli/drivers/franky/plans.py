"""EPs as robot motions: a pure planner from a :class:`Procedure` to motion steps.

No robot library is imported here, so plans (and their safety checks) are tested without one.
The six EPs of the paper (section 3, Appendix table ``random-parameter``) become:

========== ==================================================================================
swing      joint 5 (forearm roll: about the tool x axis with the hand pointing down) sweeps
           ``amplitude_deg`` peak to peak about its start angle; one back-and-forth cycle per
           ``period_s``, ``repetitions`` cycles. The held object swings like a pendulum.
shake      the same on joint 6 (wrist pitch: about the tool y axis), faster.
tap_table  from ``lift_m`` above the table (where the schedule's transit left it): down to
           ``press_m`` below contact and back up, one tap per ``period_s``.
tap_cavity the same above the ceramic surface.
squeeze    the gripper closes ``squeeze_m`` further with ``grasp_force_n`` and reopens to the
           holding width, one squeeze per ``period_s``.
slide      resting on the table, pressed ``press_m`` into it: slide ``slide_m`` along base +y
           and back, one cycle per ``period_s``.
transit    the schedule's ``motion``: ``approach``/``move``/``retreat`` go to station ``to`` at
           ``height_m`` (object bottom above the station's surface; ``retreat`` lifts the
           open hand to the carry height), ``grasp``/``release`` close/open the gripper,
           ``pause`` holds; then the arm holds until ``duration_s`` has passed.
========== ==================================================================================

Periods follow the schedule (``duration_s = period_s * repetitions``): one period is one
cycle, and the rotation axes match the world's simulated driver (swing about tool x, shake
about tool y, slide along y). The paper gives amplitude and period ranges but not the motion
that realises them. Departure from the world's simulated driver: it reads ``amplitude_deg``
as a peak (±A, a sinusoid); on an FR3 that needs about 20 rad/s^2 for the paper's swing and
55 rad/s^2 for its shake, beyond the joints' 15/20 rad/s^2, so this driver reads it as the
peak-to-peak sweep. Even so a paper-range shake exceeds joint 6.

Drawn settings beyond the limits (:func:`feasible_procedure`): swing, shake, the taps and the
slide run the nearest feasible setting instead, changing one parameter. The candidates are the
shortest feasible period at the drawn amplitude and the largest feasible amplitude at the drawn
period; the one whose parameter changes by the smaller factor runs (``|log(new / drawn)|``, a
tie keeps the amplitude). A stroke's minimum time grows as the square root of its length
(acceleration-bound) or at most linearly (velocity-bound), so lengthening the period is the
nearer change whenever it helps; the amplitude shrinks where no period can help (a joint range
or the workspace). Periods are rounded up to 2 ms (each stroke a whole millisecond), amplitudes
down to 0.01 deg or 0.1 mm. Other refusals (forces, stations) stay refusals.

"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from tactilecli.drivers.base import Procedure
from tactilecli.drivers.safety import SafetyLimits
from tactilecli.errors import ConfigError, SafetyError
from tactilecli.labels import EP, TRANSIT

__all__ = [
    "ADJUSTABLE",
    "Adjustment",
    "CartesianPath",
    "EP_DEFAULTS",
    "Gripper",
    "Hold",
    "JointSweep",
    "MoveTo",
    "Squeeze",
    "Step",
    "check_plan",
    "feasible_procedure",
    "plan_procedure",
]

XYZ = tuple[float, float, float]

#: Height of the object above a station's surface while carried or after ``retreat`` (m).
CARRY_HEIGHT_M = 0.15


@dataclass(frozen=True)
class JointSweep:
    """Oscillate one joint about its current angle: ±amplitude/2, ``cycles`` back-and-forth."""

    joint: int  # 0-based
    amplitude_rad: float  # peak to peak
    cycle_s: float  # one back-and-forth cycle
    cycles: int

    def waypoints(self) -> list[tuple[float, float]]:
        """(offset from the start angle in rad, minimum time in s) in order; ends at the start.

        Every move is rest to rest; the entry and exit half-strokes get a full stroke's time so
        that they need no more acceleration than the full strokes (half a period more in all).
        """
        half, stroke = self.amplitude_rad / 2.0, self.cycle_s / 2.0
        out = [(half, stroke)]
        for k in range(self.cycles):
            out.append((-half, stroke))
            out.append((half, stroke) if k < self.cycles - 1 else (0.0, stroke))
        return out


@dataclass(frozen=True)
class CartesianPath:
    """Straight moves through end-effector offsets from the start position, orientation kept.

    ``waypoints``: ((dx, dy, dz) in m, minimum time in s) in order.
    """

    waypoints: tuple[tuple[XYZ, float], ...]

    def strokes(self) -> list[tuple[float, float]]:
        """(length in m, minimum time in s) of each straight stroke."""
        out, prev = [], (0.0, 0.0, 0.0)
        for off, t in self.waypoints:
            out.append((math.dist(prev, off), t))
            prev = off
        return out


@dataclass(frozen=True)
class Squeeze:
    """Close the gripper ``depth_m`` below its holding width with ``force_n``, then reopen."""

    depth_m: float
    force_n: float
    cycles: int
    cycle_s: float
    speed_m_s: float = 0.05


@dataclass(frozen=True)
class MoveTo:
    """Move to station ``station`` with the object bottom ``height_m`` above its surface.

    A joint-space station (``q``) ignores ``height_m``. ``via_hover``: pass the carry height
    above the target first (an approach from above).
    """

    station: str
    height_m: float = 0.0
    via_hover: bool = False


@dataclass(frozen=True)
class Gripper:
    """Open the hand, or close it on the object with the holding force."""

    action: str  # "open" | "close"


@dataclass(frozen=True)
class Hold:
    """Hold still (state keeps being published) until the procedure has lasted ``until_s``."""

    until_s: float


Step = JointSweep | CartesianPath | Squeeze | MoveTo | Gripper | Hold

#: Defaults for parameters a hand-made schedule may omit: the middle of the paper's ranges.
EP_DEFAULTS: dict[str, dict[str, float]] = {
    EP.swing.value: {"amplitude_deg": 24.0, "period_s": 0.9, "repetitions": 3},
    EP.shake.value: {"amplitude_deg": 20.0, "period_s": 0.5, "repetitions": 4},
    EP.tap_table.value: {"lift_m": 0.02, "period_s": 0.5, "repetitions": 5, "press_m": 0.002},
    EP.tap_cavity.value: {"lift_m": 0.0315, "period_s": 0.5, "repetitions": 6, "press_m": 0.002},
    EP.squeeze.value: {"grasp_force_n": 0.1, "squeeze_m": 0.008, "period_s": 3.0, "repetitions": 3},
    EP.slide.value: {"slide_m": 0.065, "period_s": 1.9, "repetitions": 3, "press_m": 0.003},
    TRANSIT: {"duration_s": 0.0, "height_m": 0.0},
}

_MOTIONS = ("approach", "grasp", "move", "pause", "release", "retreat")


def _num(proc: Procedure, key: str, *, lo: float = 0.0, hi: float = math.inf, integer: bool = False) -> float:
    defaults = EP_DEFAULTS.get(proc.ep, {})
    value = proc.params.get(key, defaults.get(key))
    what = f"procedure {proc.index} ({proc.ep}): {key}"
    if value is None:
        raise ConfigError(f"{what}: missing (expected a number)")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{what}: {value!r} (expected a finite number)")
    if integer and float(value) != int(value):
        raise ConfigError(f"{what}: {value!r} (expected a whole number)")
    if not lo <= value <= hi:
        raise ConfigError(f"{what}: {value!r} (expected {lo} <= value <= {hi})")
    return float(value)


def _transit(proc: Procedure) -> list[Step]:
    motion = proc.params.get("motion", "pause")
    if motion not in _MOTIONS:
        raise ConfigError(f"procedure {proc.index} (transit): motion={motion!r} (expected one of {', '.join(_MOTIONS)})")
    to = proc.params.get("to")
    if to is not None and (not isinstance(to, str) or not to):
        raise ConfigError(f"procedure {proc.index} (transit): to={to!r} (expected a station name)")
    height = _num(proc, "height_m", lo=-0.05, hi=1.0)
    steps: list[Step] = []
    if motion in ("approach", "move", "retreat"):
        if to is None:
            raise ConfigError(f"procedure {proc.index} (transit {motion}): 'to' missing (expected a station name)")
        if motion == "retreat":
            steps.append(MoveTo(to, max(height, CARRY_HEIGHT_M)))
        else:
            steps.append(MoveTo(to, height, via_hover=motion == "approach"))
    gripper = proc.params.get("gripper")
    if motion == "grasp" or (motion == "approach" and gripper == "open"):
        steps.insert(0 if motion == "approach" else len(steps), Gripper("close" if motion == "grasp" else "open"))
    elif motion == "release":
        steps.append(Gripper("open"))
    steps.append(Hold(_num(proc, "duration_s", hi=3600.0)))
    return steps


def plan_procedure(proc: Procedure) -> list[Step]:
    """The motion steps of one procedure. Raises ConfigError for a bad or unknown parameter."""
    if proc.ep == TRANSIT:
        return _transit(proc)
    if proc.ep not in EP_DEFAULTS:
        raise ConfigError(
            f"procedure {proc.index}: ep {proc.ep!r} (expected one of {', '.join(e.value for e in EP)} or {TRANSIT})"
        )
    reps = int(_num(proc, "repetitions", lo=1, hi=50, integer=True))
    period = _num(proc, "period_s", lo=0.05, hi=60.0)
    steps: list[Step]
    if proc.ep in (EP.swing.value, EP.shake.value):
        amp = math.radians(_num(proc, "amplitude_deg", hi=90.0))
        steps = [JointSweep(joint=4 if proc.ep == EP.swing.value else 5, amplitude_rad=amp, cycle_s=period, cycles=reps)]
    elif proc.ep in (EP.tap_table.value, EP.tap_cavity.value):
        lift = _num(proc, "lift_m", hi=0.2)
        press = _num(proc, "press_m", hi=0.02)
        wps: list[tuple[XYZ, float]] = []
        for _ in range(reps):
            wps += [((0.0, 0.0, -(lift + press)), period / 2.0), ((0.0, 0.0, 0.0), period / 2.0)]
        steps = [CartesianPath(tuple(wps))]
    elif proc.ep == EP.slide.value:
        dist = _num(proc, "slide_m", hi=0.3)
        press = _num(proc, "press_m", hi=0.02)
        settle = min(0.2, period / 4.0)
        wps = [((0.0, 0.0, -press), settle)]
        for _ in range(reps):
            wps += [((0.0, dist, -press), period / 2.0), ((0.0, 0.0, -press), period / 2.0)]
        wps.append(((0.0, 0.0, 0.0), settle))
        steps = [CartesianPath(tuple(wps))]
    else:  # squeeze
        force = _num(proc, "grasp_force_n", hi=1000.0)
        depth = _num(proc, "squeeze_m", hi=0.08)
        steps = [Squeeze(depth_m=depth, force_n=force, cycles=reps, cycle_s=period)]
    if "duration_s" in proc.params:
        steps.append(Hold(_num(proc, "duration_s", hi=3600.0)))
    return steps


def station_target(station_xyz: XYZ | None, height_m: float) -> XYZ | None:
    if station_xyz is None:
        return None
    return (station_xyz[0], station_xyz[1], station_xyz[2] + height_m)


def check_plan(
    proc: Procedure,
    steps: list[Step],
    limits: SafetyLimits,
    *,
    q_now: list[float] | None,
    station_xyz: Mapping[str, XYZ | None],
    xyz_now: XYZ | None,
) -> XYZ | None:
    """Refuse (SafetyError) a plan that exceeds ``limits``; nothing has moved yet.

    ``q_now``: joints (rad) at the start, when known, for sweep joint ranges. ``station_xyz``:
    each station's end-effector position when the object rests on its surface (joint-space
    stations: None). ``xyz_now``: the end effector at the start. Returns the end position.
    """
    what = f"procedure {proc.index} ({proc.ep})"
    xyz = xyz_now
    for step in steps:
        if isinstance(step, MoveTo):
            if step.station not in station_xyz:
                raise ConfigError(
                    f"{what}: station {step.station!r} is not configured (expected one of {', '.join(sorted(station_xyz))})"
                )
            xyz = station_target(station_xyz[step.station], step.height_m)
            if xyz is not None:
                limits.check_workspace(f"{what}: move to {step.station} at {step.height_m:.3f} m", xyz)
                if step.via_hover:
                    hover = station_target(station_xyz[step.station], CARRY_HEIGHT_M)
                    assert hover is not None
                    limits.check_workspace(f"{what}: approach over {step.station}", hover)
        elif isinstance(step, JointSweep):
            prev = 0.0
            for off, t in step.waypoints():
                limits.check_joint_stroke(what, step.joint, off - prev, t)
                prev = off
            if q_now is not None:
                for sign in (-1.0, 1.0):
                    q = list(q_now)
                    q[step.joint] += sign * step.amplitude_rad / 2.0
                    limits.check_joints(what, q)
        elif isinstance(step, CartesianPath):
            for length, t in step.strokes():
                limits.check_cartesian_stroke(what, length, t)
            if xyz is not None:
                for offset, _ in step.waypoints:
                    limits.check_workspace(what, [a + b for a, b in zip(xyz, offset)])
        elif isinstance(step, Squeeze):
            limits.check_force(what, "grasp_force_n", step.force_n, grasp=True)
            if 2.0 * step.depth_m / step.speed_m_s > step.cycle_s + 1e-9:
                raise ConfigError(
                    f"{what}: squeeze_m={step.depth_m} at {step.speed_m_s} m/s cannot close and reopen within "
                    f"period_s={step.cycle_s} (expected period_s >= {2 * step.depth_m / step.speed_m_s:.3f})"
                )
    return xyz


#: EPs whose drawn setting is adjusted to the limits, and their amplitude parameter.
ADJUSTABLE: dict[str, str] = {
    EP.swing.value: "amplitude_deg",
    EP.shake.value: "amplitude_deg",
    EP.tap_table.value: "lift_m",
    EP.tap_cavity.value: "lift_m",
    EP.slide.value: "slide_m",
}
_PERIOD_STEP_S = 0.002
_AMPLITUDE_STEP = {"amplitude_deg": 0.01, "lift_m": 0.0001, "slide_m": 0.0001}
_MAX_PERIOD_S = 60.0


@dataclass(frozen=True)
class Adjustment:
    """A procedure's drawn setting and the nearest feasible one that runs instead."""

    index: int
    ep: str
    changed: str  # "period_s" or the EP's amplitude parameter
    drawn: dict[str, float] = field(default_factory=dict)  # period_s, amplitude, duration_s (when given)
    executed: dict[str, float] = field(default_factory=dict)
    reason: str = ""  # why the drawn setting was refused

    @property
    def rule(self) -> str:
        if self.changed == "period_s":
            return "shortest feasible period at the drawn amplitude"
        return "largest feasible amplitude at the drawn period"

    def line(self) -> str:
        """The one warning line printed for this procedure."""
        amp = ADJUSTABLE[self.ep]
        return (f"procedure {self.index} ({self.ep}): drawn {amp}={self.drawn[amp]:g}, period_s={self.drawn['period_s']:g} "
                f"exceed the limits; runs {self.changed}={self.executed[self.changed]:g} ({self.rule}; "
                "--strict-eps refuses instead)")

    def to_dict(self) -> dict[str, object]:
        return {"index": self.index, "ep": self.ep, "changed": self.changed, "rule": self.rule,
                "drawn": dict(self.drawn), "executed": dict(self.executed), "reason": self.reason}


def _value(proc: Procedure, key: str) -> float:
    v = proc.params.get(key, EP_DEFAULTS.get(proc.ep, {}).get(key))
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"procedure {proc.index} ({proc.ep}): {key}={v!r} (expected a number)")
    return float(v)


def feasible_procedure(
    proc: Procedure,
    limits: SafetyLimits,
    *,
    q_now: list[float] | None,
    station_xyz: Mapping[str, XYZ | None],
    xyz_now: XYZ | None,
) -> tuple[Procedure, Adjustment | None]:
    """``proc`` if it passes :func:`check_plan`, else the nearest feasible setting (module docstring).

    Returns the procedure to run and the adjustment (None when the drawn setting runs as is).
    Raises the drawn setting's SafetyError where the EP is not adjustable or neither candidate
    is feasible, and ConfigError for bad parameters.
    """

    def ok(p: Procedure) -> bool:
        try:
            check_plan(p, plan_procedure(p), limits, q_now=q_now, station_xyz=station_xyz, xyz_now=xyz_now)
        except (SafetyError, ConfigError):
            return False
        return True

    try:
        check_plan(proc, plan_procedure(proc), limits, q_now=q_now, station_xyz=station_xyz, xyz_now=xyz_now)
        return proc, None
    except SafetyError as exc:
        error = exc
    if proc.ep not in ADJUSTABLE:
        raise error
    amp_key = ADJUSTABLE[proc.ep]
    period, amp = _value(proc, "period_s"), _value(proc, amp_key)
    reps = int(_value(proc, "repetitions"))

    def with_(period_s: float, amplitude: float) -> Procedure:
        params = dict(proc.params)
        params["period_s"] = round(period_s, 6)
        params[amp_key] = round(amplitude, 6)
        if "duration_s" in proc.params:
            params["duration_s"] = round(max(_value(proc, "duration_s"), period_s * reps), 4)
        return Procedure(proc.ep, proc.index, params)

    candidates: list[tuple[float, int, str, Procedure]] = []
    # the shortest feasible period at the drawn amplitude
    hi = period
    while hi < _MAX_PERIOD_S and not ok(with_(hi, amp)):
        hi = min(hi * 1.5, _MAX_PERIOD_S)
    if ok(with_(hi, amp)):
        lo = period
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if ok(with_(mid, amp)) else (mid, hi)
        p = math.ceil(hi / _PERIOD_STEP_S - 1e-9) * _PERIOD_STEP_S
        while not ok(with_(p, amp)) and p < _MAX_PERIOD_S:
            p += _PERIOD_STEP_S
        if ok(with_(p, amp)):
            candidates.append((abs(math.log(p / period)), 1, "period_s", with_(p, amp)))
    # the largest feasible amplitude at the drawn period
    step = _AMPLITUDE_STEP[amp_key]
    if ok(with_(period, step)):
        lo, hi = step, amp
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(with_(period, mid)) else (lo, mid)
        a = math.floor(lo / step + 1e-9) * step
        while a > step and not ok(with_(period, a)):
            a -= step
        if a > 0 and ok(with_(period, a)):
            candidates.append((abs(math.log(amp / a)), 2, amp_key, with_(period, a)))
    if not candidates:
        raise error
    _, _, changed, best = min(candidates, key=lambda c: (c[0], c[1]))
    keys = ["period_s", amp_key] + (["duration_s"] if "duration_s" in proc.params else [])
    drawn = {k: _value(proc, k) for k in keys}
    executed = {k: _value(best, k) for k in keys}
    return best, Adjustment(proc.index, proc.ep, changed, drawn, executed, str(error))
