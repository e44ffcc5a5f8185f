"""The interval libraries with their lane code as lane programs (``robur_opt.runtime.lane_programs``, what a
cache miss builds for the run at hand) against the straight-line lane code (the library built after it): the
build's wall time (the C and gcc, the derivatives derived before) and gcc's peak memory, the time of one
call of the interval Jacobian and Hessian (best of ``--repeats`` runs of ``--calls`` calls, alternated), and
that both give the same values bit for bit; with ``--solves``, IPOPT's time per iteration in whole solves
with each library, alternated.

    python benchmarks/lane_programs.py [--mechanism] [--solves 2] [--calls 100] [--repeats 15]

Each library is built from scratch in a forked process with a temporary cache (the user's cache is neither
used nor touched); the straight-line mechanism library takes two to three minutes of gcc and 2 GB.
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import os
import resource
import tempfile
import time

import casadi as ca
import numpy as np

from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_settings import MechanismSettings
from robur_opt.ocp.modes.mechanism import MechanismDrive
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.run import solve_ocp
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.runtime import background_build

from lane_maps import call_time_ms   # benchmarks/lane_maps.py, beside this script

STYLES = ("straight line", "programs")


def _problems(mechanism: bool, intervals: int) -> dict[str, PeriodicFlightOCP]:
    model, flight = default_flight_model(), FlightOCPSettings(10.0)
    seed, transcription = default_seed(model, 10.0), Collocation(intervals, 3, "radau")
    problems = {"free flight": PeriodicFlightOCP(model, flight, transcription, seed)}
    if mechanism:
        options = dataclasses.replace(MechanismSettings(), front_crank="oscillating", rear_crank="oscillating")
        problems["mechanism"] = PeriodicFlightOCP.of(MechanismDrive(model, flight, seed, options, None), transcription)
    return problems


def _build(ocp: PeriodicFlightOCP, style: str, cache: str, queue: multiprocessing.Queue) -> None:
    """In a forked process: build the interval library of ``style`` in ``cache`` as a solve does (``always``
    for the straight line; ``background`` for the programs, its builder of the straight line not started);
    the wall time (the C and gcc) and gcc's peak memory to ``queue``."""
    os.environ["ROBUR_OPT_CACHE"] = cache
    background_build.start_after_this_solve = lambda *arguments: False
    problem = ocp.build()[0]
    problem.local_blocks[0].derivatives.derivatives_to_compile   # derived before the clock
    start = time.perf_counter()
    functions = problem.interval_functions("always" if style == STYLES[0] else "background")
    wall = time.perf_counter() - start
    built = functions[0] is not problem.local_blocks[0].function
    queue.put((built, wall, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024))


def build(ocp: PeriodicFlightOCP, style: str, cache: str) -> tuple[bool, float, float]:
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    process = context.Process(target=_build, args=(ocp, style, cache, queue))
    process.start()
    figures = queue.get()
    process.join()
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mechanism", action="store_true", help="also the mechanism in the loop (minutes of gcc)")
    parser.add_argument("--solves", type=int, default=0, help="whole solves with each library, alternated")
    parser.add_argument("--calls", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    os.environ.pop("ROBUR_OPT_POINT_LANES", None)
    with tempfile.TemporaryDirectory() as straight, tempfile.TemporaryDirectory() as programs:
        caches = dict(zip(STYLES, (straight, programs)))
        problems = _problems(args.mechanism, 25)
        print(f"{'problem':>12s} {'lane code':>13s} {'build [s]':>9s} {'gcc peak [MB]':>13s}")
        functions: dict[tuple[str, str], list[ca.Function]] = {}
        for name, ocp in problems.items():
            for style in STYLES:
                built, wall, peak_MB = build(ocp, style, caches[style])
                print(f"{name:>12s} {style:>13s} {wall:9.1f} {peak_MB:13.0f}" + ("" if built else "  (not built)"))
                os.environ["ROBUR_OPT_CACHE"] = caches[style]
                functions[name, style] = ocp.build()[0].interval_functions("cached")
        print(f"\n{'problem':>12s} {'function':>9s} {'straight [ms]':>13s} {'programs [ms]':>13s} {'ratio':>6s}"
              "  same values")
        rng = np.random.default_rng(0)
        for name in problems:
            straight, programs = functions[name, STYLES[0]][1:], functions[name, STYLES[1]][1:]
            for label, a, b in zip(("Jacobian", "Hessian"), straight, programs):
                arguments = [ca.DM(0.5 + 0.1 * rng.normal(size=a.sparsity_in(i).shape)) for i in range(a.n_in())]
                arguments[1] = ca.DM([0.2, 1.0 / 25])   # the interval's start and width
                same = np.array_equal(np.asarray(a(*arguments).nonzeros()), np.asarray(b(*arguments).nonzeros()))
                best = [np.inf, np.inf]
                for _ in range(args.repeats):
                    best[0] = min(best[0], call_time_ms(a, arguments, args.calls))
                    best[1] = min(best[1], call_time_ms(b, arguments, args.calls))
                print(f"{name:>12s} {label:>9s} {best[0]:13.3f} {best[1]:13.3f} {best[1] / best[0]:6.2f}  {same}")
        if args.solves:
            solve_both(args.mechanism, args.solves, caches)


def solve_both(mechanism: bool, solves: int, caches: dict[str, str]) -> None:
    """IPOPT's time per iteration with each library (free flight at N = 50, the mechanism at N = 12, both
    cranks oscillating), the libraries alternated; each solve loads its library (``compile='cached'``)."""
    print(f"\n{'problem':>12s} {'lane code':>13s} {'iterations':>10s} {'solve [s]':>9s} {'ms / iteration':>14s}  W/kg")
    cases = {"free flight": 50, "mechanism": 12} if mechanism else {"free flight": 50}
    for name, intervals in cases.items():
        ocp = _problems(name == "mechanism", intervals)[name]
        for _ in range(solves):
            for style in STYLES:
                os.environ["ROBUR_OPT_CACHE"] = caches[style]
                _, record = solve_ocp(ocp, IpoptSettings(compile="cached"), verify_solution=False)
                iterations, seconds = record["iterations"], record["solve_time_s"]
                print(f"{name:>12s} {record['solver']['interval_lane_code']!s:>13s} {iterations:10d} {seconds:9.2f} "
                      f"{1e3 * seconds / max(iterations, 1):14.1f}  {record['specific_power_W_per_kg']:.6f}")


if __name__ == "__main__":
    main()
