"""Independent tasks side by side in forked worker processes, as many at a time as the machine has cores.

A task is an index into work this process already holds (problems, models, settings): the workers are forked
from it and inherit all of it, so nothing of CasADi is ever pickled; a task returns plain numbers (arrays,
dicts), which come back.  Used where MUMPS's one-solve-per-process rule and the single-threaded compiled
callbacks leave cores idle: a mechanism solve's crank-mode combinations, a sweep's starts from the seeds,
``size``'s speeds.

Workers start as every pool's do (:func:`robur_opt.runtime.worker_process.start_worker`: Ctrl-C ignored between
solves, a solve's own handler stopping it at its next iteration; one interval thread; they end once their
parent died).  On an interrupt or a task's error the other tasks are stopped and none is taken for a
result.  Where ``fork`` is not available, inside another pool's worker, in a process that runs other threads
(a notebook's kernel: a lock a thread holds at the fork would stay held in the worker), or for one task or
one core, the tasks run one after the other in this process.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from robur_opt.runtime import background_import, settings
from robur_opt.runtime.codegen import wait_for_beside_builds
from robur_opt.runtime.worker_process import start_worker

WORKERS_VARIABLE = "ROBUR_OPT_WORKERS"
"""Environment variable: at most this many tasks side by side (default: the cores this process may use)."""

T = TypeVar("T")


class WorkerDied(OSError):
    """A worker process ended without returning its task's value (killed, out of memory, crashed): an
    environment fault, reported in one line like the others."""


_TASK: list[Callable[[int], Any]] = []   # read by the forked workers (set before they start)


def forked_workers(tasks: int) -> int:
    """How many of ``tasks`` run at a time: ``$ROBUR_OPT_WORKERS`` when set, else the cores this process may
    use; one where ``fork`` is not available, inside a worker process of another pool (a study's or a GA's:
    that pool already shares the cores), and where this process runs other threads (only a single-threaded
    process is forked)."""
    limit = settings.workers()
    if limit is None:
        limit = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(tasks, limit)) if may_fork() else 1


def may_fork() -> bool:
    """Whether this process may fork a helper: ``fork`` is available, this is no worker process of a pool
    (that pool already shares the cores), and no other thread runs here (a lock a thread holds at the fork
    would stay held in the child; an import begun on :mod:`robur_opt.runtime.background_import`'s thread, and a
    library begun by :func:`robur_opt.runtime.codegen.compile_beside`, are waited for)."""
    if "fork" not in multiprocessing.get_all_start_methods() or multiprocessing.parent_process() is not None:
        return False
    background_import.wait()
    wait_for_beside_builds()
    return threading.active_count() == 1


def run_forked(task: Callable[[int], T], count: int, on_done: Callable[[int, T], None] | None = None,
               workers: int | None = None) -> list[T]:
    """``[task(0), ..., task(count - 1)]``, computed side by side on at most ``workers`` forked processes
    (and at most :func:`forked_workers`); ``on_done(index, value)`` is called here as each ends, in the
    order they end.  ``task`` runs in a worker and its value must pickle."""
    workers = min(forked_workers(count), workers or count)
    values: list[Any] = [None] * count
    if workers == 1:
        for index in range(count):
            values[index] = task(index)
            if on_done is not None:
                on_done(index, values[index])
        return values
    if _TASK:
        raise RuntimeError("run_forked is not re-entrant")
    _TASK.append(task)
    try:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                 initializer=start_worker, initargs=(os.getpid(),)) as pool:
            futures = {pool.submit(_run, index): index for index in range(count)}
            try:
                for future in as_completed(futures):
                    index = futures[future]
                    values[index] = future.result()
                    if on_done is not None:
                        on_done(index, values[index])
            except BrokenProcessPool as error:
                _interrupt(pool)
                raise WorkerDied(f"a worker process ended without its result (killed, or out of memory?): {error}; "
                                 f"${WORKERS_VARIABLE}=1 runs the tasks one after the other in this process") from None
            except BaseException:   # an interrupt, or one task's error: the others stop, none is a result
                _interrupt(pool)
                raise
    finally:
        _TASK.clear()
    return values


def _run(index: int) -> Any:
    """In a worker: the task of ``index``."""
    return _TASK[0](index)


def _interrupt(pool: ProcessPoolExecutor) -> None:
    """Ask every worker of ``pool`` to stop its solve (SIGINT, as Ctrl-C would; a ``kill -INT`` of this
    process alone does not reach them) and drop the tasks not yet started."""
    for process in list(getattr(pool, "_processes", {}).values()):
        with contextlib.suppress(OSError):   # gone already
            os.kill(process.pid, signal.SIGINT)
    pool.shutdown(wait=True, cancel_futures=True)
