"""The compiled interval derivatives with their point functions in SIMD lanes (``robur_opt.runtime.lane_maps``)
against CasADi's scalar C: the time to build each library (its C and gcc), and the time of one call of the interval Jacobian
and Hessian (best of ``--repeats`` runs of ``--calls`` calls, the two libraries alternated), with the check
that both give the same values bit for bit.

    python benchmarks/lane_maps.py [--mechanism] [--calls 100] [--repeats 15]

Each library is built from scratch in a temporary cache (``ROBUR_OPT_CACHE``; the user's cache is neither
used nor touched): about a minute of gcc each for free flight, two to three for the mechanism
(``--mechanism``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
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


def compiled_derivatives(ocp: PeriodicFlightOCP, lanes: bool) -> tuple[list[ca.Function], float]:
    """The problem's compiled interval Jacobian and Hessian, built in a fresh cache with lanes on or off,
    and the build's wall time (the C and gcc)."""
    os.environ["ROBUR_OPT_POINT_LANES"] = "1" if lanes else "0"
    with tempfile.TemporaryDirectory() as cache:
        os.environ["ROBUR_OPT_CACHE"] = cache
        problem = ocp.build()[0]
        problem.local_blocks[0].derivatives.jacobian   # derived (or loaded) before the clock starts
        start = time.perf_counter()
        functions = problem.interval_functions("always")
        return functions[1:], time.perf_counter() - start


def call_time_ms(function: ca.Function, arguments: list[ca.DM], calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        function(*arguments)
    return (time.perf_counter() - start) / calls * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mechanism", action="store_true", help="also the mechanism in the loop (minutes of gcc)")
    parser.add_argument("--calls", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    model, settings = default_flight_model(), FlightOCPSettings(10.0)
    seed, transcription = default_seed(model, 10.0), Collocation(25, 3, "radau")
    problems = {"free flight": PeriodicFlightOCP(model, settings, transcription, seed)}
    if args.mechanism:
        options = dataclasses.replace(MechanismSettings(), front_crank="oscillating", rear_crank="oscillating")
        problems["mechanism"] = PeriodicFlightOCP.of(MechanismDrive(model, settings, seed, options, None), transcription)
    saved = {k: os.environ.get(k) for k in ("ROBUR_OPT_POINT_LANES", "ROBUR_OPT_CACHE")}
    print(f"{'problem':>12s} {'function':>9s} {'scalar [ms]':>11s} {'lanes [ms]':>10s} {'ratio':>6s} "
          f"{'build scalar [s]':>16s} {'build lanes [s]':>15s}  same values")
    try:
        for name, ocp in problems.items():
            scalar, gcc_scalar = compiled_derivatives(ocp, lanes=False)
            in_lanes, gcc_lanes = compiled_derivatives(ocp, lanes=True)
            rng = np.random.default_rng(0)
            for label, plain, lane in zip(("Jacobian", "Hessian"), scalar, in_lanes):
                arguments = [ca.DM(0.5 + 0.1 * rng.normal(size=plain.sparsity_in(i).shape)) for i in range(plain.n_in())]
                arguments[1] = ca.DM([0.2, 1.0 / transcription.intervals])   # the interval's start and width
                same = np.array_equal(np.asarray(plain(*arguments).nonzeros()), np.asarray(lane(*arguments).nonzeros()))
                best = {"scalar": np.inf, "lanes": np.inf}
                for _ in range(args.repeats):
                    best["scalar"] = min(best["scalar"], call_time_ms(plain, arguments, args.calls))
                    best["lanes"] = min(best["lanes"], call_time_ms(lane, arguments, args.calls))
                print(f"{name:>12s} {label:>9s} {best['scalar']:11.3f} {best['lanes']:10.3f} "
                      f"{best['scalar'] / best['lanes']:6.2f} {gcc_scalar:16.0f} {gcc_lanes:15.0f}  {same}")
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


if __name__ == "__main__":
    main()
