"""The EP scheduler: the paper's six EPs in order, randomised per trial, with the transits between.

Randomisation follows the paper's table ``random-parameter`` (Appendix A), sampled uniformly per
trial from a seed (integer counts inclusive):

| EP | amplitude | lift | grasp force | slide | period | repetitions |
|---|---|---|---|---|---|---|
| swing | 20-28 deg | | | | 0.8-1.0 s | 3 |
| shake | 20-30 deg | | | | 0.35-0.5 s | 3-5 |
| tap_cavity | | 3.0-3.3 cm | | | 0.2-0.8 s | 5-8 |
| tap_table | | 1.5-2.5 cm | | | 0.4-0.6 s | 4-7 |
| squeeze | | | 0.1 N | | | 3 |
| slide | | | | 5-8 cm | 1.6-2.2 s | 3 |

Transits (approach, grasp, move between stations, set down, pauses, release, retreat) are
planned from the state each EP needs (held in the air, hovering over the table or over the
ceramic surface, standing on the table), so any subset of EPs (``eps=``) gets a valid schedule.
Transit time is spread over the moves in fixed proportions: ``transit_s=198`` gives the paper's
~223 s trial, the ``small`` preset's 25 s gives ~50 s.

Procedure params (SI, unit in the name): transits carry ``motion`` (approach | grasp | move |
pause | release | retreat), ``to`` (table | ceramic), ``height_m`` (object bottom above the
station's surface at the end of the move), ``gripper`` (open | closed) and ``duration_s``; EPs
carry their randomised parameters and ``duration_s``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from tactilecli.drivers.base import Procedure
from tactilecli.errors import ConfigError
from tactilecli.labels import EP, EP_ORDER, TRANSIT

__all__ = ["PRESETS", "Schedule", "ScheduleOptions", "make_schedule", "parse_eps"]

CARRY_HEIGHT_M = 0.15
SWING_HEIGHT_M = 0.20


@dataclass(frozen=True)
class ScheduleOptions:
    """transit_s: total transit time (s), spread over the moves; pause_weight: weight of one
    pause relative to a move (1.0); squeeze_m: how far the fingers close past first contact (m);
    squeeze_period_s: one squeeze cycle (close, hold, open) (s)."""

    transit_s: float = 198.0
    pause_weight: float = 0.35
    squeeze_m: float = 0.008
    squeeze_period_s: float = 3.0

    def __post_init__(self) -> None:
        if not self.transit_s > 0:
            raise ConfigError(f"schedule: transit_s={self.transit_s}; expected > 0 s")


PRESETS: dict[str, ScheduleOptions] = {
    "paper": ScheduleOptions(transit_s=198.0),
    "small": ScheduleOptions(transit_s=25.0),
}

#: relative duration of each transit kind (a pause is ``pause_weight``)
_WEIGHTS = {"approach": 1.2, "grasp": 0.5, "move": 1.0, "carry": 1.8, "release": 0.5, "retreat": 1.0}


@dataclass(frozen=True)
class Schedule:
    """A trial's procedures in order, with the seed and options that made it."""

    procedures: tuple[Procedure, ...]
    seed: int
    eps: tuple[str, ...]
    options: ScheduleOptions

    @property
    def duration_s(self) -> float:
        return float(sum(float(p.params["duration_s"]) for p in self.procedures))

    def to_json(self) -> str:
        return json.dumps({"seed": self.seed, "eps": list(self.eps),
                           "procedures": [{"ep": p.ep, "index": p.index, "params": dict(p.params)}
                                          for p in self.procedures]}, sort_keys=True)

    def __iter__(self) -> Iterator[Procedure]:
        return iter(self.procedures)

    def __len__(self) -> int:
        return len(self.procedures)


def parse_eps(text: str | Iterable[str] | None) -> tuple[str, ...]:
    """``"swing,shake"`` -> ("swing", "shake") in the paper's order; None -> all six."""
    if text is None:
        return tuple(e.value for e in EP_ORDER)
    items = [t.strip() for t in (text.split(",") if isinstance(text, str) else text) if t.strip()]
    valid = [e.value for e in EP_ORDER]
    bad = [t for t in items if t not in valid]
    if bad or not items:
        raise ConfigError(f"--eps {text!r}: unknown EP(s) {bad or '(none given)'}; expected a comma list of "
                          f"{', '.join(valid)}")
    return tuple(e for e in valid if e in items)


def _ep_params(ep: str, rng: np.random.Generator, opt: ScheduleOptions) -> dict[str, float | int | str]:
    u = lambda lo, hi: round(float(rng.uniform(lo, hi)), 4)  # noqa: E731
    ri = lambda lo, hi: int(rng.integers(lo, hi + 1))  # noqa: E731
    if ep == EP.swing:
        p: dict[str, float | int | str] = {"amplitude_deg": u(20, 28), "period_s": u(0.8, 1.0), "repetitions": 3}
    elif ep == EP.shake:
        p = {"amplitude_deg": u(20, 30), "period_s": u(0.35, 0.5), "repetitions": ri(3, 5)}
    elif ep == EP.tap_cavity:
        p = {"lift_m": u(0.030, 0.033), "period_s": u(0.2, 0.8), "repetitions": ri(5, 8)}
    elif ep == EP.tap_table:
        p = {"lift_m": u(0.015, 0.025), "period_s": u(0.4, 0.6), "repetitions": ri(4, 7)}
    elif ep == EP.squeeze:
        p = {"grasp_force_n": 0.1, "squeeze_m": opt.squeeze_m, "period_s": opt.squeeze_period_s, "repetitions": 3}
    elif ep == EP.slide:
        p = {"slide_m": u(0.05, 0.08), "period_s": u(1.6, 2.2), "repetitions": 3}
    else:  # pragma: no cover - parse_eps guards
        raise ConfigError(f"EP {ep!r}")
    p["duration_s"] = round(float(p["period_s"]) * int(p["repetitions"]), 4)
    return p


# state: (station, resting) ; resting=True means the object stands on the station's surface
_NEEDS = {"swing": ("table", False), "shake": ("table", False), "tap_table": ("table", False),
          "tap_cavity": ("ceramic", False), "squeeze": ("table", True), "slide": ("table", True)}


def make_schedule(seed: int, *, eps: str | Iterable[str] | None = None,
                  options: ScheduleOptions | str = "paper") -> Schedule:
    """The schedule of one trial: approach and grasp, the chosen EPs in the paper's order with
    the transits each needs, release and retreat. Same seed and options, same schedule."""
    opt = PRESETS[options] if isinstance(options, str) and options in PRESETS else options
    if isinstance(opt, str):
        raise ConfigError(f"schedule preset {options!r}: expected one of {', '.join(PRESETS)}")
    chosen = parse_eps(eps)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x5C4ED]))
    steps: list[tuple[str, dict[str, float | int | str]]] = []  # (ep or transit kind, params)

    def transit(kind: str, to: str, height: float, gripper: str) -> None:
        steps.append((kind, {"motion": "move" if kind == "carry" else kind, "to": to, "height_m": height,
                             "gripper": gripper}))

    transit("approach", "table", 0.0, "open")
    transit("grasp", "table", 0.0, "closed")
    station, resting, height = "table", True, 0.0
    for ep in chosen:
        params = _ep_params(ep, rng, opt)
        want_station, want_rest = _NEEDS[ep]
        if ep in ("tap_table", "tap_cavity"):
            want_height = float(params["lift_m"])
        elif ep in ("swing", "shake"):
            want_height = SWING_HEIGHT_M
        else:
            want_height = 0.0
        if want_station != station:
            if height < CARRY_HEIGHT_M:
                transit("move", station, CARRY_HEIGHT_M, "closed")
            transit("carry", want_station, CARRY_HEIGHT_M, "closed")
            station, height = want_station, CARRY_HEIGHT_M
        if abs(want_height - height) > 1e-9:
            transit("move", station, want_height, "closed")
            height = want_height
        resting = want_rest
        steps.append(("pause", {"motion": "pause", "to": station, "height_m": height, "gripper": "closed"}))
        steps.append((ep, params))
    if station != "table":
        transit("move", station, CARRY_HEIGHT_M, "closed")
        transit("carry", "table", CARRY_HEIGHT_M, "closed")
    if height > 0.0:
        transit("move", "table", 0.0, "closed")
    del resting
    steps.append(("pause", {"motion": "pause", "to": "table", "height_m": 0.0, "gripper": "closed"}))
    transit("release", "table", 0.0, "open")
    transit("retreat", "table", 0.0, "open")

    weights = np.array([opt.pause_weight if k == "pause" else _WEIGHTS.get(k, 0.0)
                        for k, _ in steps], dtype=np.float64)
    jitter = np.exp(rng.normal(0.0, 0.1, size=len(steps)))
    durations = opt.transit_s * weights * jitter / float(np.sum(weights * jitter))
    procedures = []
    for i, ((kind, params), w, d) in enumerate(zip(steps, weights, durations)):
        if kind in _NEEDS:
            procedures.append(Procedure(kind, i, params))
        else:
            assert w > 0
            procedures.append(Procedure(TRANSIT, i, {**params, "duration_s": round(float(d), 4)}))
    return Schedule(tuple(procedures), int(seed), chosen, opt)


def schedule_from_procedures(procedures: Sequence[Procedure]) -> Schedule:
    """Wrap a hand-made procedure list (indices renumbered in order)."""
    procs = tuple(Procedure(p.ep, i, dict(p.params)) for i, p in enumerate(procedures))
    for p in procs:
        if "duration_s" not in p.params:
            raise ConfigError(f"procedure {p.index} ({p.ep}): params lack duration_s")
    eps = tuple(p.ep for p in procs if p.ep != TRANSIT)
    return Schedule(procs, 0, eps, ScheduleOptions())
