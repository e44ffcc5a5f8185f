"""Independent periodic solves side by side, one forked process each (:mod:`robur_opt.runtime.forked_tasks`).

A solve runs IPOPT and its interval functions on one core (compiled; MUMPS's BLAS on one thread), and MUMPS
cannot run two solves in one process at once, so independent problems (the crank-mode combinations of a
mechanism solve, a sweep's starts from the seeds) go to worker processes.  Each worker inherits the
problems, the derived interval functions and the loaded libraries; it sends back only numbers: the
solver's result, the decoded beat, its dense series and its record.  The answers are the solves' own, bit
for bit: a problem's iterates do not depend on which process or how many threads run it.

The first problem is built here before the workers start, so that its interval functions are derived or
compiled once (a compile on first use would otherwise run in every worker) and the workers find them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from robur_opt.runtime import forked_workers, run_forked
from robur_opt.ocp.periodic_flight import PeriodicFlightOCP
from robur_opt.ocp.run import solve_ocp
from robur_opt.ocp.solution import OCPSolution
from robur_opt.ocp.solver import IpoptSettings


def solve_side_by_side(ocps: Sequence[PeriodicFlightOCP],
                       ipopt: IpoptSettings | Sequence[IpoptSettings | None] | None = None,
                       on_done: Callable[[int, OCPSolution], None] | None = None,
                       workers: int | None = None) -> list[OCPSolution]:
    """Solve each of ``ocps`` (built, solved and decoded, not verified: see
    :func:`robur_opt.ocp.run.verify_record`), side by side on at most ``workers`` processes (and at most
    :func:`robur_opt.runtime.forked_tasks.forked_workers`).

    Parameters
    ----------
    ocps : sequence of PeriodicFlightOCP
        Independent problems.
    ipopt : IpoptSettings or sequence of them, optional
        The solver settings of every solve, or of each (None: the defaults).
    on_done : callable, optional
        Called with (index, solution) as each solve ends, in the order they end.
    workers : int, optional
        At most this many processes at a time.

    Returns
    -------
    list of OCPSolution
        In the order of ``ocps``, each with its record.
    """
    settings = [s or IpoptSettings() for s in (ipopt if isinstance(ipopt, Sequence) else [ipopt] * len(ocps))]
    if len(settings) != len(ocps):
        raise ValueError(f"{len(settings)} solver settings for {len(ocps)} problems")
    workers = min(forked_workers(len(ocps)), workers or len(ocps))
    built: list[tuple[Any, Any, float] | None] = [None] * len(ocps)
    if workers > 1:
        first = ocps[0]
        start = time.perf_counter()
        problem, objective = first.build()
        built[0] = (problem, objective, time.perf_counter() - start)
        # derives or compiles the interval functions here, once, for every worker
        problem.interval_functions(first.compile_policy(settings[0].compile))

    def solve(index: int) -> tuple[Any, ...]:
        solution, record = solve_ocp(ocps[index], settings[index], verify_solution=False, built=built[index])
        return solution.result, solution.beat, solution.mean_power_W, solution.regularisation_W, solution.dense, record

    solutions: dict[int, OCPSolution] = {}

    def finished(index: int, numbers: tuple[Any, ...]) -> None:
        result, beat, mean_power, regularisation, dense, record = numbers
        solutions[index] = OCPSolution(ocps[index].mode, result, beat, mean_power, regularisation, dense, record)
        if on_done is not None:
            on_done(index, solutions[index])

    run_forked(solve, len(ocps), finished, workers)
    return [solutions[index] for index in range(len(ocps))]
