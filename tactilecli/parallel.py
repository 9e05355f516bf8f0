"""Worker-process pools: spawned (never forked), one BLAS/OpenMP thread per worker.

Every parallel stage of the toolkit (benchmark build, ingest, experiment seeds, demo recording)
parallelises across processes. Two things go wrong otherwise on a small machine:

* a forked child of a process that has used OpenMP (torch, numpy's BLAS) can hang inside the
  OpenMP runtime, so workers are spawned;
* each spawned worker would start as many BLAS / OpenMP threads as there are cores, and N
  workers x N busy-waiting threads on N cores slow each other down by orders of magnitude (seen
  here: a 2 s trial took over 20 minutes beside a torch training job). Workers therefore start
  with ``OMP_NUM_THREADS`` / ``OPENBLAS_NUM_THREADS`` / ``MKL_NUM_THREADS`` = 1 (read by the
  libraries when they load, so they are set in the environment the children inherit), unless the
  user set them.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

__all__ = ["THREAD_VARS", "worker_pool"]

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def worker_pool(jobs: int, *, initializer: Callable[..., Any] | None = None,
                initargs: tuple[Any, ...] = ()) -> Iterator[ProcessPoolExecutor]:
    """A spawn-context ``ProcessPoolExecutor`` of ``jobs`` single-threaded workers.

    Processes are started lazily by the executor on submit, so the thread variables stay set in
    this process for the pool's lifetime (this process's own libraries are already loaded and do
    not read them again) and are restored afterwards.
    """
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    for k in THREAD_VARS:
        os.environ.setdefault(k, "1")
    try:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=initializer, initargs=initargs) as pool:
            yield pool
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
