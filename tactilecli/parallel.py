"""Worker-process pools: spawned (never forked), one BLAS/OpenMP thread per worker, one interrupt rule.

Every parallel stage of the toolkit (benchmark build, ingest, experiment seeds, demo recording)
parallelises across processes through :func:`worker_pool`. Three things go wrong otherwise:

* a forked child of a process that has used OpenMP (torch, numpy's BLAS) can hang inside the
  OpenMP runtime, so workers are spawned;
* each spawned worker would start as many BLAS / OpenMP threads as there are cores, and N
  workers x N busy-waiting threads on N cores slow each other down by orders of magnitude (seen
  here: a 2 s trial took over 20 minutes beside a torch training job). Workers therefore start
  with ``OMP_NUM_THREADS`` / ``OPENBLAS_NUM_THREADS`` / ``MKL_NUM_THREADS`` = 1 (read by the
  libraries when they load, so they are set in the environment the children inherit), unless the
  user set them;
* Ctrl-C reaches every process of the terminal's foreground group. Workers that handle it print
  their own tracebacks, and a parent that waits for running work (``ProcessPoolExecutor``'s
  default shutdown) hangs as long as the slowest task, or for ever on a worker blocked on a pipe.

The interrupt rule, the same for every pool:

* workers never see SIGINT: they are started with SIGINT blocked (so not even their interpreter
  start-up can be interrupted) and ignore it from their first line of Python;
* when the body of ``with worker_pool(...)`` raises (Ctrl-C, or an error from one task), the
  parent cancels the pending tasks, sends SIGTERM to the workers (the default action: they die
  at once, even inside a C call, and print nothing), waits at most :data:`TERMINATE_GRACE_S`
  seconds, SIGKILLs what is left, then re-raises;
* a worker's half-written files are the caller's to remove: each caller deletes its staging
  folder or its tasks' ``.partial`` files as the exception passes through. The CLI prints one
  line and exits 130 (:func:`tactilecli.cli._common.cli_command`, which also ignores every later
  SIGINT, so a second Ctrl-C never gives a traceback).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

__all__ = ["TERMINATE_GRACE_S", "THREAD_VARS", "worker_pool"]

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

#: Seconds a worker has to exit after SIGTERM before it is SIGKILLed.
TERMINATE_GRACE_S = 2.0

_HAS_SIGMASK = hasattr(signal, "pthread_sigmask")


def _init_worker(initializer: Callable[..., Any] | None, initargs: tuple[Any, ...]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if _HAS_SIGMASK:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # ignored now; a pending one is dropped
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the parent's stop: immediate, even inside a C call
    if initializer is not None:
        initializer(*initargs)


@contextmanager
def _sigint_blocked() -> Iterator[None]:
    """Block SIGINT in this thread: a process spawned meanwhile inherits the mask (a pending SIGINT is kept)."""
    if not _HAS_SIGMASK:
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class _Pool(ProcessPoolExecutor):
    """Spawns its workers (on submit) with SIGINT blocked."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        with _sigint_blocked():
            return super().submit(fn, *args, **kwargs)


def _stop(pool: _Pool) -> None:
    """Cancel pending tasks, terminate the workers (SIGTERM, then SIGKILL after the grace time)."""
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if in_main else None  # a 2nd Ctrl-C waits
    try:
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        deadline = time.monotonic() + TERMINATE_GRACE_S
        for p in procs:
            p.join(max(0.0, deadline - time.monotonic()))
        for p in procs:
            if p.is_alive():
                p.kill()
                p.join(1.0)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


@contextmanager
def worker_pool(jobs: int, *, initializer: Callable[..., Any] | None = None,
                initargs: tuple[Any, ...] = ()) -> Iterator[ProcessPoolExecutor]:
    """A spawn-context ``ProcessPoolExecutor`` of ``jobs`` single-threaded workers, stopped on any exception.

    Processes are started lazily by the executor on submit, so the thread variables stay set in
    this process for the pool's lifetime (this process's own libraries are already loaded and do
    not read them again) and are restored afterwards. If the ``with`` body raises, pending tasks
    are cancelled and the workers terminated before the exception goes on (see the module
    docstring); do not cancel futures yourself (the pool does it with its own bookkeeping).
    """
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    for k in THREAD_VARS:
        os.environ.setdefault(k, "1")
    try:
        ctx = multiprocessing.get_context("spawn")
        pool = _Pool(max_workers=jobs, mp_context=ctx, initializer=_init_worker, initargs=(initializer, initargs))
        try:
            yield pool
        except BaseException:
            _stop(pool)
            raise
        pool.shutdown(wait=True)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
