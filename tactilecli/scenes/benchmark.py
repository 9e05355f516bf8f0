"""Build the paper-shaped benchmark as recordings: DIR/<split>/<trial_id>.mcap + DIR/benchmark.json.

Each trial goes through the same capture session and simulated driver as ``tactilecli capture``
(:mod:`tactilecli.drivers`, imported lazily so that the CLI's ``--help`` stays light; ``scenes``
sits above ``drivers``, the physics core in :mod:`tactilecli.world` below them). Trials run in parallel processes; each
is written as ``<trial_id>.mcap.partial`` and renamed when complete, so an interrupted build
resumes where it stopped (a finished file is deterministic and is kept).
"""

from __future__ import annotations

import os
from concurrent.futures import FIRST_COMPLETED, wait
from pathlib import Path

from tactilecli.errors import ConfigError
from tactilecli.jsonio import write_json
from tactilecli.parallel import worker_pool
from tactilecli.progress import ProgressFn
from tactilecli.world.catalogue import TrialPlan, plan_trials

__all__ = ["BENCHMARK_FORMAT", "build_benchmark", "preset_summary"]

BENCHMARK_FORMAT = "tactilecli-benchmark"


def _one(plan: TrialPlan, path: str, preset: str) -> str:
    from tactilecli.drivers.trials import capture_plan

    final = Path(path)
    partial = final.with_name(final.name + ".partial")
    try:
        capture_plan(plan, partial, preset=preset)
    except BaseException:  # interrupted or failed: no partial file left behind
        partial.unlink(missing_ok=True)
        raise
    os.replace(partial, final)
    return plan.trial_id


def preset_summary(preset: str) -> dict[str, object]:
    """Trials per split and the expected recording length of a preset."""
    from tactilecli.drivers.schedule import make_schedule

    plans = plan_trials(preset)
    counts: dict[str, int] = {}
    for p in plans:
        counts[p.split] = counts.get(p.split, 0) + 1
    durations = [make_schedule(p.seed, options=preset).duration_s for p in plans]
    return {"preset": preset, "trials": counts, "n_trials": len(plans),
            "mean_trial_s": round(sum(durations) / len(durations), 1), "total_s": round(sum(durations), 1)}


def build_benchmark(out: str | Path, *, preset: str = "small", jobs: int = 1, seed: int = 0,
                    on_progress: ProgressFn | None = None) -> Path:
    """Write every trial of ``preset`` under ``out`` and the manifest ``out/benchmark.json``."""
    if jobs < 1:
        raise ConfigError(f"--jobs {jobs}: expected >= 1")
    plans = plan_trials(preset, seed)
    root = Path(out)
    try:
        for split in ("train", "seen", "unseen"):
            (root / split).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {root}: cannot create folder ({exc.strerror})") from exc
    todo = [(p, root / p.split / f"{p.trial_id}.mcap") for p in plans]
    pending = [(p, f) for p, f in todo if not f.exists()]
    done = len(todo) - len(pending)
    total = len(todo)
    if on_progress:
        on_progress(done, total, f"{done} already built" if done else "")
    if pending:
        if jobs == 1:
            for p, f in pending:
                _one(p, str(f), preset)
                done += 1
                if on_progress:
                    on_progress(done, total, p.trial_id)
        else:
            # spawned single-threaded workers: see tactilecli.parallel
            try:
                with worker_pool(jobs) as pool:  # on an error or Ctrl-C: cancels the rest, terminates workers
                    futures = {pool.submit(_one, p, str(f), preset) for p, f in pending}
                    while futures:
                        finished, futures = wait(futures, return_when=FIRST_COMPLETED)
                        for fut in finished:
                            tid = fut.result()
                            done += 1
                            if on_progress:
                                on_progress(done, total, tid)
            except BaseException:  # a worker killed mid-trial leaves its partial file
                for _, f in pending:
                    f.with_name(f.name + ".partial").unlink(missing_ok=True)
                raise
    manifest = {
        "format": BENCHMARK_FORMAT, "version": 1, "preset": preset, "seed": seed,
        "splits": {split: [f"{p.split}/{p.trial_id}.mcap" for p in plans if p.split == split]
                   for split in ("train", "seen", "unseen")},
        "n_trials": total,
    }
    return write_json(root / "benchmark.json", manifest)


