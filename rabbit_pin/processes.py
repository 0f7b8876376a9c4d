"""Processes that end with their parent: the initializer of every local process pool, and the
forked map of the multi-start.

A process pool's workers outlive a parent killed by SIGKILL (``kill -9``, the OOM killer): they
go on solving for nobody. :func:`die_with_parent` ties a worker to its parent:
PR_SET_PDEATHSIG on Linux, and a watchdog thread polling ``os.getppid()`` elsewhere (and for a
parent that dies while the initializer runs). Use it as
``ProcessPoolExecutor(..., initializer=die_with_parent)``. :func:`forked_map` runs jobs on such
a pool of forked workers.

Ctrl-C reaches every process of the terminal's group: a worker waiting for a job printed a
KeyboardInterrupt traceback of its own. Workers therefore ignore SIGINT (:func:`die_with_parent`)
and the parent, interrupted, ends them (:func:`stop_workers`): one line from the command, however
many workers.
"""

from __future__ import annotations

import ctypes
import numbers
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import current_process, get_context

from .errors import InvalidArgumentError

#: Seconds between the watchdog's checks that the parent process is alive.
WATCHDOG_PERIOD = 1.0
#: prctl option: the signal the kernel sends this process when its parent dies (Linux).
PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Make this (worker) process end when its parent does: PR_SET_PDEATHSIG on Linux, and a
    daemon thread polling os.getppid() (other systems, and a parent that dies while this
    runs); and ignore Ctrl-C, which the parent handles (:func:`stop_workers`). The
    ``initializer`` of the sweep's ``ProcessPoolExecutor`` and of :func:`forked_map`'s pools.
    """
    parent = os.getppid()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and ends us
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the watchdog alone
            pass

    def watch() -> None:
        while True:
            time.sleep(WATCHDOG_PERIOD)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="rabbit-pin-parent-watchdog", daemon=True).start()


#: Worker processes per core a pool may have: more only share the cores (each worker is a
#: process of its own, with its own copy of the problem); ``--workers 1000000000`` tried to
#: fork that many.
WORKERS_PER_CORE = 4


def check_workers(workers, name: str = "workers") -> int | None:
    """``workers``: None (the default: one per core) or an integer in 1 .. 4 per core."""
    if workers is None:
        return None
    high = WORKERS_PER_CORE * (os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
        raise InvalidArgumentError(
            f"{name}={workers!r}; expected an integer >= 1 (or None: all cores)"
        )
    if workers > high:
        raise InvalidArgumentError(
            f"{name}={workers}; expected at most {high} ({WORKERS_PER_CORE} per core of this "
            "machine: more processes only share the cores)"
        )
    return int(workers)


#: The function and jobs of the pool being started (:func:`forked_map`): forked workers inherit
#: them, so the jobs (a robot, a problem) are not pickled to each (about 40 ms of a default
#: solve's 80 ms of pool overhead).
_FORKED: tuple[Callable, list] | None = None
#: The last :func:`forked_map` pool, its workers idle: it is shut down (fully, joined) once
#: the next pool's workers have forked, while they run, or at exit by concurrent.futures.
_IDLE: ProcessPoolExecutor | None = None


def _run_forked(i: int):
    """Job i of the pool's :data:`_FORKED` (in a forked worker)."""
    fn, jobs = _FORKED
    return fn(jobs[i])


def forked_map(
    fn: Callable[[object], dict],
    jobs: list,
    workers: int,
    early: Callable[[dict], None] | None = None,
) -> list[dict]:
    """``fn`` of every job, on ``workers`` forked processes (results in job order), or here
    when one worker or one job is asked or this process is daemonic (a pool's or a Dask
    worker, which may not start processes of its own).

    ``early`` (optional) is called here, at most once, with the first result whose
    ``"feasible"`` is true that arrives while other jobs still run and a worker is idle.
    """
    global _FORKED, _IDLE
    if not (workers > 1 and len(jobs) > 1 and not current_process().daemon):
        return [fn(j) for j in jobs]
    n = min(workers, len(jobs))
    ex = ProcessPoolExecutor(n, mp_context=get_context("fork"), initializer=die_with_parent)
    _FORKED = (fn, jobs)  # every worker forks at the first submit (the fork start method)
    finished = False
    try:
        futures = [ex.submit(_run_forked, i) for i in range(len(jobs))]
        _retire_idle()  # the new workers have forked (at the first submit): the last pool goes
        pending = set(futures)
        while pending and early is not None:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            feasible = [f.result() for f in futures if f in done and f.result()["feasible"]]
            # a worker is idle once fewer jobs are left than workers
            if feasible and pending and len(pending) < n:
                early(feasible[0])
                early = None
        results = [f.result() for f in futures]
        finished = True
        return results
    finally:
        _FORKED = None
        if finished:  # kept, idle, to be shut down off a later solve (joining costs ~12 ms)
            _IDLE = ex
        else:  # an error or Ctrl-C: the workers' jobs are of no use, end them
            stop_workers(ex)


def stop_workers(executor: ProcessPoolExecutor) -> None:
    """End a pool now: terminate its worker processes (which ignore Ctrl-C) instead of waiting
    for the jobs they run, then shut it down. A parent interrupted or failing calls this, so
    that it neither waits minutes for solves nobody will read nor leaves them running."""
    # ProcessPoolExecutor._processes (pid -> Process) is CPython's; 3.14 has terminate_workers()
    for proc in list((getattr(executor, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.terminate()
    executor.shutdown(wait=True, cancel_futures=True)


def _retire_idle() -> None:
    """Shut the idle pool down and join it. Not ``shutdown(wait=False)`` at the end of
    :func:`forked_map`: that pool would still be closing its pipes when the interpreter
    exits, and concurrent.futures' exit hook (CPython 3.11) writes to them unlocked: a process
    that exited right after a few solves sometimes printed ``OSError: [Errno 9] Bad file
    descriptor``. An idle pool is woken and joined cleanly by that hook."""
    global _IDLE
    if _IDLE is not None:
        _IDLE.shutdown(wait=True)
        _IDLE = None
