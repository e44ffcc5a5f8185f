"""Independent periodic solves side by side: one process each, as many at a time as the machine has cores.

A solve runs IPOPT and its interval functions on one core (compiled; MUMPS's BLAS on one thread), and MUMPS
cannot run two solves in one process at once, so independent problems (the crank-mode combinations of a
mechanism solve) go to forked worker processes.  Each worker inherits the problems, the derived interval
functions and the loaded libraries from this process (nothing of CasADi is pickled); it sends back only
numbers: the solver's result, the decoded beat, its dense series and its record.  The answers are the
solves' own, bit for bit: a problem's iterates do not depend on which process or how many threads run it.

The first problem is built here before the workers start, so that its interval functions are derived or
compiled once (a compile on first use would otherwise run in every worker) and the workers find them.
Where ``fork`` is not available, or for one problem or one core, the solves run one after the other here.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from typing import Any

from robur_opt.errors import UserInputError
from robur_opt.ocp.periodic_flight import PeriodicFlightOCP
from robur_opt.ocp.run import solve_ocp
from robur_opt.ocp.solution import OCPSolution
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.ocp.structured_nlp import INTERVAL_THREADS_VARIABLE
from robur_opt.worker_process import exit_with_parent

WORKERS_VARIABLE = "ROBUR_OPT_WORKERS"
"""Environment variable: at most this many solves side by side (default: the cores this process may use)."""


@dataclass
class _Job:
    ocp: PeriodicFlightOCP
    ipopt: IpoptSettings
    built: tuple[Any, Any, float] | None = None   # (problem, objective, seconds) built before the workers started


_JOBS: list[_Job] = []   # read by the forked workers (set before they start)


def side_by_side_workers(problems: int) -> int:
    """How many of ``problems`` solves run at a time: ``$ROBUR_OPT_WORKERS`` when set, else the cores this
    process may use; one where ``fork`` is not available, and inside a worker process of another pool (a
    study's or a GA's: that pool already shares the cores)."""
    if "fork" not in multiprocessing.get_all_start_methods() or multiprocessing.parent_process() is not None:
        return 1
    if WORKERS_VARIABLE in os.environ:
        try:
            limit = max(1, int(os.environ[WORKERS_VARIABLE]))
        except ValueError:
            raise UserInputError(f"${WORKERS_VARIABLE}={os.environ[WORKERS_VARIABLE]!r} must be a whole number "
                                 "of processes") from None
    else:
        limit = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(problems, limit))


def solve_side_by_side(ocps: Sequence[PeriodicFlightOCP],
                       ipopt: IpoptSettings | Sequence[IpoptSettings | None] | None = None,
                       on_done: Callable[[int, OCPSolution], None] | None = None,
                       workers: int | None = None) -> list[OCPSolution]:
    """Solve each of ``ocps`` (built, solved and decoded, not verified: see
    :func:`robur_opt.ocp.run.verify_record`), side by side on ``workers`` processes
    (:func:`side_by_side_workers` when None).

    Parameters
    ----------
    ocps : sequence of PeriodicFlightOCP
        Independent problems.
    ipopt : IpoptSettings or sequence of them, optional
        The solver settings of every solve, or of each (None: the defaults).
    on_done : callable, optional
        Called with (index, solution) as each solve ends, in the order they end.
    workers : int, optional
        Processes at a time.

    Returns
    -------
    list of OCPSolution
        In the order of ``ocps``, each with its record.
    """
    settings = [s or IpoptSettings() for s in (ipopt if isinstance(ipopt, Sequence) else [ipopt] * len(ocps))]
    if len(settings) != len(ocps):
        raise ValueError(f"{len(settings)} solver settings for {len(ocps)} problems")
    workers = side_by_side_workers(len(ocps)) if workers is None else max(1, min(workers, len(ocps)))
    solutions: list[OCPSolution | None] = [None] * len(ocps)
    if workers == 1:
        for index, ocp in enumerate(ocps):
            solutions[index] = solve_ocp(ocp, settings[index], verify_solution=False)[0]
            if on_done is not None:
                on_done(index, solutions[index])
        return solutions
    global _JOBS
    first = ocps[0]
    resolved = replace(settings[0], compile=first.compile_policy(settings[0].compile))
    start = time.perf_counter()
    problem, objective = first.build()
    built = (problem, objective, time.perf_counter() - start)
    problem.mapped_nlp(objective, resolved.compile)   # derives or compiles the interval functions here, once
    _JOBS = [_Job(ocp, settings[index], built if index == 0 else None) for index, ocp in enumerate(ocps)]
    try:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                 initializer=_start_worker, initargs=(os.getpid(),)) as pool:
            futures = {pool.submit(_solve_job, index): index for index in range(len(ocps))}
            try:
                for future in as_completed(futures):
                    index = futures[future]
                    result, beat, mean_power, regularisation, dense, record = future.result()
                    solutions[index] = OCPSolution(ocps[index].mode, result, beat, mean_power, regularisation, dense,
                                                   record)
                    if on_done is not None:
                        on_done(index, solutions[index])
            except BaseException:   # an interrupt, or one solve's error: the others stop, none is a result
                _interrupt(pool)
                raise
    finally:
        _JOBS = []
    return solutions


def _start_worker(parent_pid: int) -> None:
    """A worker maps its interval functions on one thread (the processes share the cores) unless the user
    said otherwise, and ends once its parent died.  Ctrl-C stops its solve at the next iteration (the
    solver's own handler, see :mod:`robur_opt.ocp.solver`) and is ignored between solves."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.setdefault(INTERVAL_THREADS_VARIABLE, "1")
    exit_with_parent(parent_pid)


def _interrupt(pool: ProcessPoolExecutor) -> None:
    """Ask every worker of ``pool`` to stop its solve (SIGINT, as Ctrl-C would; a ``kill -INT`` of this
    process alone does not reach them) and drop the solves not yet started."""
    for process in list(getattr(pool, "_processes", {}).values()):
        with contextlib.suppress(ProcessLookupError, OSError):
            os.kill(process.pid, signal.SIGINT)
    pool.shutdown(wait=True, cancel_futures=True)


def _solve_job(index: int) -> tuple[Any, ...]:
    """In a worker: solve job ``index`` and return its numbers (picklable; the mode stays with the caller)."""
    job = _JOBS[index]
    solution, record = solve_ocp(job.ocp, job.ipopt, verify_solution=False, built=job.built)
    return solution.result, solution.beat, solution.mean_power_W, solution.regularisation_W, solution.dense, record
