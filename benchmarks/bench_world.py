"""Benchmark: synthetic world generation speed (issue 3).

Times, in one run on one process:
- ``capture``: a full paper-preset trial (~223 s) through the sim driver and capture session,
  INCLUDING writing the MCAP file (zstd), for one object of each content class;
- ``sensors``: the sensor model alone on the same trajectories;
- the alternative: the straightforward dense modal synthesis (each resonator run by
  scipy.signal.lfilter over the whole trial) against ours (resonators run only over the
  excited stretches), on the same excitations.
Prints one JSON document.
"""

from __future__ import annotations

import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

from tactilecli.drivers.schedule import make_schedule
from tactilecli.drivers.sim import make_sim_driver
from tactilecli.drivers.trials import capture_plan
from tactilecli.world.audio import AudioEngine, Excitation
from tactilecli.world.catalogue import plan_trials


def pick_plans():
    plans = plan_trials("paper")
    out = []
    for content in ("empty", "liquid", "granular", "solid"):
        out.append(next(p for p in plans if p.obj.content == content))
    return out


class _Null:
    def joint_state(self, *a):
        pass

    def wrench(self, *a):
        pass

    def twist(self, *a):
        pass


def main() -> None:
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for plan in pick_plans():
            sched = make_schedule(plan.seed, options="paper")
            t, c = time.perf_counter(), time.process_time()
            path = capture_plan(plan, Path(tmp) / f"{plan.trial_id}.mcap", preset="paper")
            t_capture, c_capture = time.perf_counter() - t, time.process_time() - c
            robot, mic = make_sim_driver(plan.obj, seed=plan.seed, placement=plan.placement)
            robot.connect()
            t, c = time.perf_counter(), time.process_time()
            for proc in sched:
                robot.execute(proc, _Null())
                mic.read()
            t_sensors, c_sensors = time.perf_counter() - t, time.process_time() - c
            results.append({"trial": plan.trial_id, "duration_s": round(sched.duration_s, 2),
                            "capture_wall_s": round(t_capture, 3), "capture_cpu_s": round(c_capture, 3),
                            "sensors_wall_s": round(t_sensors, 3), "sensors_cpu_s": round(c_sensors, 3),
                            "capture_x_realtime": round(sched.duration_s / c_capture, 1),
                            "sensors_x_realtime": round(sched.duration_s / c_sensors, 1),
                            "file_mb": round(path.stat().st_size / 1e6, 1)})
    # modal synthesis: ours (active stretches) vs dense lfilter over the whole trial
    plan = pick_plans()[1]
    n = int(223 * 44100)
    rng = np.random.default_rng(0)
    k = 400
    exc = Excitation(np.sort(rng.integers(0, n - 44100, k)), rng.uniform(0.001, 0.1, k), np.full(k, 1e-3),
                     rng.integers(0, 3, k).astype(np.int8))
    # cluster the impulses like EPs do: 400 impulses inside 30 s of the 223 s
    exc.sample[:] = np.sort(exc.sample % (30 * 44100) + 40 * 44100)
    eng = AudioEngine(plan.obj, seed=1)
    t = time.process_time()
    y_ours = np.zeros((eng.n_mics, n), np.float32)
    eng._modal(y_ours, n, exc, {})
    t_ours = time.process_time() - t
    t = time.process_time()
    x = np.zeros((eng.freq.size, n))
    for s, j in zip(exc.sample, exc.impulse):
        x[:, s] += j / eng.modal_mass
    y = np.zeros((eng.freq.size, n))
    for m in range(eng.freq.size):
        y[m] = lfilter([1.0], [1.0, -eng.poles[m]], x[m]).real
    t_dense = time.process_time() - t
    doc = {
        "benchmark": "world", "machine": platform.processor() or platform.machine(), "python": platform.python_version(),
        "trials": results,
        "note": "x_realtime = trial duration / CPU seconds of this process (one core); wall times also given",
        "capture_x_realtime_mean": round(float(np.mean([r["capture_x_realtime"] for r in results])), 1),
        "sensors_x_realtime_mean": round(float(np.mean([r["sensors_x_realtime"] for r in results])), 1),
        "modal_synthesis": {"samples": n, "modes": int(eng.freq.size), "impulses": k, "ours_s": round(t_ours, 3),
                            "dense_lfilter_s": round(t_dense, 3), "speedup": round(t_dense / t_ours, 1)},
    }
    print(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
