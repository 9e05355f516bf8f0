"""A first capture with defaults: all six EPs on franky-sim, adjusted EPs recorded and within limits."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tactilecli.drivers.base import Procedure
from tactilecli.drivers.franky.plans import check_plan, plan_procedure
from tactilecli.drivers.safety import SafetyLimits
from tactilecli.recording import read_recording

pytestmark = pytest.mark.slow

CLI = [sys.executable, "-m", "tactilecli.cli.main"]
#: what libfranka reports when the real-time UDP exchange with the (simulated) robot is missed
_LINK_LOST = "libfranka: UDP receive: Timeout"


#: what the driver's watchdog writes when a libfranka call never returns (franky-sim stopped answering)
_NO_ANSWER = "the robot or the hand stopped answering"

#: a plan Ruckig rejected on every one of the driver's retries, from the state a starved
#: franky-sim reports: error -110 (its execution-time calculation) in 2 of 9 clean-clone CI runs,
#: once after the driver's three settled retries (PLAN_RETRY_SETTLE_S) of a station move, and
#: -101 (trajectory duration) once, on a transit; any Ruckig code gets the test's one retry
_PLAN_REJECTED = "Motion planner failed with error code"
#: a gripper command past its deadline (travel + 5 s): seen once in a clean-clone run, a 2 s
#: gripper open of the starved franky-sim's hand not done in 5.6 s
_HAND_LATE = "the Franka Hand did not finish the"


def _capture(cmd: list[str]) -> subprocess.CompletedProcess[str]:
    """Run the capture (51 s of motion); 300 s is a backstop only: the driver itself ends a
    capture whose robot stops answering after 30 s, with one line."""
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**os.environ, "COLUMNS": "300"})
    except subprocess.TimeoutExpired as exc:
        err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        return subprocess.CompletedProcess(cmd, -9, "", err + "\ncapture timed out after 300 s")


def test_default_six_ep_capture_runs_adjusted_eps_within_the_limits(franky_sim, tmp_path: Path) -> None:
    cfg = tmp_path / "sim.yaml"
    cfg.write_text("relative_dynamics_factor: 0.8\nworld: true\n")
    out = tmp_path / "first.mcap"
    cmd = [*CLI, "capture", "--driver", "franky", "--robot", franky_sim.host, "--mic", "world", "--driver-config",
           str(cfg), "--object", "jar-01:liquid-half", "--preset", "small", "--seed", "1", "--out", str(out), "--json"]
    res = _capture(cmd)
    if res.returncode != 0 and any(s in res.stderr for s in (_LINK_LOST, _NO_ANSWER, _PLAN_REJECTED, _HAND_LATE)):
        # franky-sim answers libfranka's 1 kHz loop in real time; on a CPU-starved test machine
        # (a parallel test worker on 2 cores) it can miss the UDP exchange, or (seen once in six
        # CI runs, not reproduced in 5 loaded runs since) stop answering a command. That is the
        # simulator, not the EP adjustment under test: one retry on a fresh file. Rejected plans
        # and squeezes outside their window are retried by the driver itself first; a plan still
        # rejected after those retries gets this one retry too, as does a gripper command past its
        # deadline; any other failure fails at once.
        out.unlink(missing_ok=True)
        res = _capture(cmd)
    assert res.returncode == 0, res.stderr[-3000:]
    rec = read_recording(out)
    trial = rec.metadata["tactilecli.trial"]
    adjustments = json.loads(trial["ep_adjustments"])
    assert trial["strict_eps"] == "false"
    assert "shake" in {a["ep"] for a in adjustments}
    # one warning line per adjusted EP, naming it
    warnings = [line for line in res.stderr.splitlines() if line.startswith("warning: procedure")]
    assert len(warnings) == len(adjustments)
    for a, line in zip(adjustments, warnings):
        assert f"procedure {a['index']} ({a['ep']})" in line
        assert f"runs {a['changed']}=" in line
    begins = [e for e in rec.events if e.kind == "begin"]
    assert [e.ep for e in begins] == ["swing", "shake", "tap_table", "tap_cavity", "squeeze", "slide"]
    ends = [e for e in rec.events if e.kind == "end"]
    assert len(ends) == 6 and not any(e.params.get("interrupted") for e in ends)
    by_index = {a["index"]: a for a in adjustments}
    limits = SafetyLimits()
    for e in begins:
        a = by_index.get(e.index)
        if a is not None:  # the event carries what ran, and what was drawn
            assert e.params["adjusted"] == a["changed"]
            for k, v in a["executed"].items():
                assert e.params[k] == pytest.approx(v)
                assert e.params[f"drawn_{k}"] == pytest.approx(a["drawn"][k])
        # every executed setting passes the FR3 limits (stroke times; no joint ranges here)
        params = {k: v for k, v in e.params.items() if not k.startswith("drawn_") and k != "adjusted"}
        proc = Procedure(e.ep, e.index, params)
        check_plan(proc, plan_procedure(proc), limits, q_now=None, station_xyz={}, xyz_now=None)
    assert json.loads(res.stdout)["eps"] == ["swing", "shake", "tap_table", "tap_cavity", "squeeze", "slide"]
