"""The EP scheduler: order, the paper's randomisation ranges, durations, subsets."""

from __future__ import annotations

import json

import pytest

from tactilecli.drivers.schedule import ScheduleOptions, make_schedule, parse_eps
from tactilecli.errors import ConfigError
from tactilecli.labels import EP_ORDER

RANGES = {
    "swing": {"amplitude_deg": (20, 28), "period_s": (0.8, 1.0), "repetitions": (3, 3)},
    "shake": {"amplitude_deg": (20, 30), "period_s": (0.35, 0.5), "repetitions": (3, 5)},
    "tap_cavity": {"lift_m": (0.03, 0.033), "period_s": (0.2, 0.8), "repetitions": (5, 8)},
    "tap_table": {"lift_m": (0.015, 0.025), "period_s": (0.4, 0.6), "repetitions": (4, 7)},
    "squeeze": {"grasp_force_n": (0.1, 0.1), "repetitions": (3, 3)},
    "slide": {"slide_m": (0.05, 0.08), "period_s": (1.6, 2.2), "repetitions": (3, 3)},
}


@pytest.mark.parametrize("seed", range(12))
def test_six_eps_in_order_with_paper_ranges(seed: int) -> None:
    s = make_schedule(seed)
    eps = [p.ep for p in s if p.ep != "transit"]
    assert eps == [e.value for e in EP_ORDER]
    assert [p.index for p in s] == list(range(len(s)))
    for p in s:
        for key, (lo, hi) in RANGES.get(p.ep, {}).items():
            assert lo <= p.params[key] <= hi, (p.ep, key, p.params[key])
    assert 205 < s.duration_s < 240  # the paper's ~223 s


def test_durations_and_determinism() -> None:
    import numpy as np

    paper = [make_schedule(i).duration_s for i in range(40)]
    small = [make_schedule(i, options="small").duration_s for i in range(40)]
    assert abs(np.mean(paper) - 223) < 5 and 40 < np.mean(small) < 60
    assert make_schedule(7).to_json() == make_schedule(7).to_json()
    assert make_schedule(7).to_json() != make_schedule(8).to_json()
    reps = {make_schedule(i).procedures[0].params["duration_s"] for i in range(5)}
    assert len(reps) > 1
    doc = json.loads(make_schedule(3).to_json())
    assert doc["seed"] == 3 and len(doc["procedures"]) == len(make_schedule(3))


def test_subset_gets_the_transits_it_needs() -> None:
    s = make_schedule(1, eps="slide,tap_cavity", options="small")
    assert s.eps == ("tap_cavity", "slide")
    kinds = [(p.ep, p.params.get("to")) for p in s]
    i_cav = kinds.index(("tap_cavity", None))
    assert any(k == ("transit", "ceramic") for k in kinds[:i_cav])  # carried to the ceramic first
    assert s.procedures[-1].params["motion"] == "retreat"
    assert [p.ep for p in make_schedule(2, eps=["swing"])] .count("swing") == 1


@pytest.mark.parametrize("eps", ["", "swing,spin", "tap"])
def test_bad_eps(eps: str) -> None:
    with pytest.raises(ConfigError, match="--eps"):
        parse_eps(eps)


def test_bad_options() -> None:
    with pytest.raises(ConfigError, match="transit_s"):
        ScheduleOptions(transit_s=0)
    with pytest.raises(ConfigError, match="preset"):
        make_schedule(0, options="huge")
