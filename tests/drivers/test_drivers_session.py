"""Capture session with the simulated driver: contents, determinism, Ctrl-C and hard kill."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from tactilecli.drivers.base import Procedure
from tactilecli.drivers.registry import DriverRequest, load_driver_config, make_driver
from tactilecli.drivers.schedule import make_schedule
from tactilecli.drivers.session import capture
from tactilecli.drivers.trials import capture_trial
from tactilecli.errors import ConfigError, DriverError, RecordingError, SafetyError
from tactilecli.recording import load_topic_map, read_recording
from tactilecli.recording.topicmap import StreamSource
from tactilecli.world.objects import parse_spec

OBJ = "jar-01:liquid-half"


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_capture_writes_a_complete_trial(tmp_path: Path) -> None:
    obj = parse_spec(OBJ)
    out = capture_trial(obj, tmp_path / "t.mcap", seed=4, eps="swing,tap_table,squeeze", preset="small")
    rec = read_recording(out)
    assert rec.warnings == ()
    assert [(e.ep, e.kind) for e in rec.events] == [("swing", "begin"), ("swing", "end"), ("tap_table", "begin"),
                                                    ("tap_table", "end"), ("squeeze", "begin"), ("squeeze", "end")]
    assert rec.events[0].params["amplitude_deg"] > 19
    dur = (rec.end_ns - rec.start_ns) / 1e9
    sched = make_schedule(4, eps="swing,tap_table,squeeze", options="small")
    assert dur == pytest.approx(sched.duration_s, abs=0.05)
    for series in (rec.wrench, rec.velocity):
        assert np.all(np.diff(series.stamps_ns) == 10_000_000)  # 100 Hz
    assert rec.joints is not None and rec.joints.position.shape[1] == 8
    assert rec.audio is not None and rec.audio.channels == 2 and rec.audio.sample_rate == 44100
    assert rec.audio.samples.shape[0] == pytest.approx(dur * 44100, abs=1100)
    md = rec.metadata
    assert md["tactilecli.object"]["content"] == "liquid" and md["tactilecli.trial"]["driver"] == "sim"
    assert md["tactilecli.trial"]["format_version"] == "1"
    # the object's weight shows while held in the air (swing), not while it stands on the table
    # (read in the base frame: the stiffness-frame wrench the default map ingests turns with the wrist)
    assert rec.wrench_topic == "/franka/ee_wrench_k"
    base = read_recording(out, replace(load_topic_map("tactilecli"), wrench=StreamSource("/franka/ee_wrench")))
    t = base.wrench.stamps_ns
    sw = (t >= rec.events[0].t_ns) & (t < rec.events[1].t_ns)
    sq = (t >= rec.events[4].t_ns) & (t < rec.events[5].t_ns)
    weight = base.wrench.values[sq, 2].mean() - base.wrench.values[sw, 2].mean()
    assert weight == pytest.approx(obj.total_mass_kg * 9.81, abs=1.5)


@pytest.mark.slow
def test_same_seed_same_bytes_other_seed_other_bytes(tmp_path: Path) -> None:
    obj = parse_spec(OBJ)
    a = capture_trial(obj, tmp_path / "a.mcap", seed=11, eps="shake,slide", preset="small")
    b = capture_trial(obj, tmp_path / "b.mcap", seed=11, eps="shake,slide", preset="small")
    c = capture_trial(obj, tmp_path / "c.mcap", seed=12, eps="shake,slide", preset="small")
    assert sha(a) == sha(b) != sha(c)


def test_ctrl_c_finalises_a_valid_file(tmp_path: Path) -> None:
    obj = parse_spec(OBJ)
    robot, mic = make_driver("sim", DriverRequest(obj, seed=1))
    seen = {"n": 0}

    def interrupt(topic: str, t_ns: int, payload: object) -> None:
        if topic == "/franka/ee_wrench_k":  # the wrench stream ingest reads
            seen["n"] += 1
            if seen["n"] == 1500:
                raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        capture(robot, mic, make_schedule(1, options="small"), tmp_path / "i.mcap",
                metadata={"tactilecli.object": obj.metadata()}, observers=[interrupt])
    rec = read_recording(tmp_path / "i.mcap")
    assert rec.warnings == ()  # finalised: summary present, nothing to recover
    assert rec.wrench.values.shape[0] == 1500
    assert rec.events and rec.events[-1].kind == "end" and rec.events[-1].params.get("interrupted") is True
    end = rec.metadata["tactilecli.trial_end"]
    assert end["status"] == "interrupted" and end["reason"].startswith("interrupted")
    with (tmp_path / "i.mcap").open("rb") as f:
        assert int(end["last_stamp_ns"]) == make_reader(f).get_summary().statistics.message_end_time
    assert 0 < int(end["procedures_done"]) < int(end["procedures_total"]) == 25
    assert end["stopped_in"].split(" #")[0] == rec.events[-1].ep


def test_recording_starts_at_the_first_sensor_stamp_and_ends_with_an_end_record(tmp_path: Path) -> None:
    out = capture_trial(parse_spec(OBJ), tmp_path / "s.mcap", seed=3, eps="swing", preset="small")
    rec = read_recording(out)
    with out.open("rb") as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics
        log_times = [m.log_time for _s, _c, m in reader.iter_messages()]
    first_stamp = min(int(rec.wrench.stamps_ns[0]), int(rec.velocity.stamps_ns[0]), int(rec.joints.stamps_ns[0]),
                      int(rec.audio.stamps_ns[0]), rec.events[0].t_ns)
    assert first_stamp > 1_600_000_000 * 10**9  # the sim robot's clock, not 1970
    assert stats.message_start_time == first_stamp == min(log_times)
    assert stats.message_end_time == max(log_times) <= rec.end_ns  # end_ns: the last audio sample's time
    end = rec.metadata["tactilecli.trial_end"]
    assert end == {"status": "complete", "last_stamp_ns": str(stats.message_end_time), "procedures_done": end["procedures_total"],
                   "procedures_total": str(len(make_schedule(3, eps="swing", options="small")))}


def test_a_failing_capture_records_why(tmp_path: Path) -> None:
    obj = parse_spec(OBJ)
    robot, mic = make_driver("sim", DriverRequest(obj, seed=1))
    seen = {"n": 0}

    def fail(topic: str, t_ns: int, payload: object) -> None:
        if topic == "/franka/ee_wrench":
            seen["n"] += 1
            if seen["n"] == 300:
                raise RuntimeError("live decoder lost its model")

    with pytest.raises(RuntimeError):
        capture(robot, mic, make_schedule(1, options="small"), tmp_path / "f.mcap", metadata={}, observers=[fail])
    end = read_recording(tmp_path / "f.mcap").metadata["tactilecli.trial_end"]
    assert end["status"] == "failed" and end["reason"] == "RuntimeError: live decoder lost its model"


KILL_SCRIPT = """
import sys
from tactilecli.drivers.trials import capture_trial
from tactilecli.world.objects import parse_spec
capture_trial(parse_spec("jar-01:liquid-half"), sys.argv[1], seed=2, preset="paper", config={"pace": 20})
"""


@pytest.mark.slow
def test_sigkill_leaves_a_recoverable_file(tmp_path: Path) -> None:
    out = tmp_path / "k.mcap"
    proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(out)], env={**os.environ})
    deadline = time.time() + 120
    while time.time() < deadline and (not out.exists() or out.stat().st_size < 3_000_000):
        if proc.poll() is not None:
            pytest.fail("capture finished before it could be killed")
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    rec = read_recording(out)
    assert any("recovered" in w for w in rec.warnings), rec.warnings
    assert rec.wrench is not None and rec.wrench.values.shape[0] > 100
    assert rec.audio is not None and rec.audio.samples.shape[0] > 44100
    assert (rec.end_ns - rec.start_ns) / 1e9 < 200  # cut before the 223 s trial ended
    from tactilecli.recording.inspect import NO_END_RECORD, inspect_recording

    assert "tactilecli.trial_end" not in rec.metadata
    assert inspect_recording(out)["trial_end"] == {"status": None, "note": NO_END_RECORD}


def test_safety_refusal_before_motion(tmp_path: Path) -> None:
    obj = parse_spec(OBJ)
    robot, mic = make_driver("sim", DriverRequest(obj))
    bad = [Procedure("swing", 0, {"amplitude_deg": 80.0, "period_s": 0.9, "repetitions": 3, "duration_s": 2.7})]
    with pytest.raises(SafetyError, match="amplitude_deg=80"):
        capture(robot, mic, bad, tmp_path / "s.mcap", metadata={})
    assert not (tmp_path / "s.mcap").exists()


def test_errors(tmp_path: Path) -> None:
    obj = parse_spec(OBJ)
    with pytest.raises(ConfigError, match="--driver 'ur5'"):
        make_driver("ur5", DriverRequest(obj))
    with pytest.raises(ConfigError, match="needs --object"):
        make_driver("sim", DriverRequest(None))
    with pytest.raises(ConfigError, match="needs --robot"):
        make_driver("franky", DriverRequest(obj))
    robot, mic = make_driver("sim", DriverRequest(obj))
    with pytest.raises(RecordingError, match="does not exist"):
        capture(robot, mic, make_schedule(0), tmp_path / "no" / "x.mcap", metadata={})
    with pytest.raises(DriverError, match="before connect"):
        robot.execute(make_schedule(0).procedures[0], None)  # type: ignore[arg-type]
    wide = parse_spec("radius=0.045,height=0.1,material=glass,rigidity=rigid")
    robot, mic = make_driver("sim", DriverRequest(wide))
    with pytest.raises(DriverError, match="gripper opens"):
        capture(robot, mic, make_schedule(0), tmp_path / "w.mcap", metadata={})
    cfg = tmp_path / "c.yaml"
    cfg.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="expected a mapping"):
        load_driver_config(cfg)
    cfg.write_text("n_mics: [\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_driver_config(cfg)
    with pytest.raises(ConfigError, match="cannot read"):
        load_driver_config(tmp_path / "missing.json")
    cfg.write_text("n_mics: 3\n")
    robot, mic = make_driver("sim", DriverRequest(obj, config=load_driver_config(cfg)))
    assert mic.channels == 3


def test_a_failed_capture_keeps_its_error_when_the_clock_fails_too(tmp_path: Path) -> None:
    """A robot whose link fails mid-EP may not answer clock_ns() in the cleanup either (franky's
    'Net Exception'): the capture's own error surfaces, not the cleanup's, and the end record says
    'failed'."""
    obj = parse_spec(OBJ)
    robot, mic = make_driver("sim", DriverRequest(obj, seed=1))
    seen = {"n": 0, "broken": False}
    clock = robot.clock_ns

    def broken_clock() -> int:
        if seen["broken"]:
            raise RuntimeError("Net Exception")
        return clock()

    robot.clock_ns = broken_clock  # type: ignore[method-assign]

    def fail(topic: str, t_ns: int, payload: object) -> None:
        if topic == "/franka/ee_wrench_k":
            seen["n"] += 1
            if seen["n"] == 1500:  # inside an EP (the Ctrl-C test stops in one at this count)
                seen["broken"] = True
                raise DriverError("robot 127.0.0.1: link lost")

    with pytest.raises(DriverError, match="link lost"):
        capture(robot, mic, make_schedule(1, options="small"), tmp_path / "f.mcap", metadata={}, observers=[fail])
    end = read_recording(tmp_path / "f.mcap").metadata["tactilecli.trial_end"]
    assert end["status"] == "failed" and "link lost" in end["reason"]


def test_pace_holds_the_sim_to_a_multiple_of_real_time_and_keeps_the_bytes(tmp_path: Path) -> None:
    obj = parse_spec(OBJ)
    free = capture_trial(obj, tmp_path / "free.mcap", seed=3, eps="tap_table", preset="small")
    t0 = time.monotonic()
    paced = capture_trial(obj, tmp_path / "paced.mcap", seed=3, eps="tap_table", preset="small",
                          config={"pace": 4.0})
    wall = time.monotonic() - t0
    dur = make_schedule(3, eps="tap_table", options="small").duration_s
    assert wall >= dur / 4.0 * 0.95  # never ahead of 4x real time (the first stamp starts the clock)
    assert sha(free) == sha(paced)  # pacing waits; it changes no byte


@pytest.mark.parametrize("bad", [0, -1, "fast", True, float("inf")])
def test_pace_must_be_a_positive_number(bad: object) -> None:
    with pytest.raises(ConfigError, match="pace="):
        make_driver("sim", DriverRequest(parse_spec(OBJ), config={"pace": bad}))


def test_sim_driver_config_names_unknown_keys() -> None:
    with pytest.raises(ConfigError, match="unknown key.*n_mic\\b.*expected n_mics, pace"):
        make_driver("sim", DriverRequest(parse_spec(OBJ), config={"n_mic": 2}))


def test_packed_series_writes_the_per_message_bytes(tmp_path: Path) -> None:
    # without observers the session packs each procedure's states at once (_Sink.series); with
    # one it makes the per-message calls: the files must not differ by a byte
    seen: list[str] = []
    plain = capture_trial(parse_spec(OBJ), tmp_path / "a.mcap", seed=6, eps="swing,tap_table", preset="small")
    observed = capture_trial(parse_spec(OBJ), tmp_path / "b.mcap", seed=6, eps="swing,tap_table", preset="small",
                             observers=[lambda topic, t, payload: seen.append(topic)])
    assert seen.count("/franka/joint_states") > 1000
    assert hashlib.sha256(plain.read_bytes()).digest() == hashlib.sha256(observed.read_bytes()).digest()
