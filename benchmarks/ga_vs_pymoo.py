"""The epsilon-MOGA against pymoo's NSGA-II on ZDT1-3 at the same budget, and generations per second on the
flight problem.

    pip install -e ".[benchmark]"   # pymoo, a benchmark dependency only
    python benchmarks/ga_vs_pymoo.py [--evaluations 25000] [--seeds 3]

For each problem: hypervolume (reference (1.1, 1.1)) and IGD+ of the final result (our epsilon archive;
pymoo's final non-dominated population) and the wall time, as means over seeds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robur_opt.ga.algorithm import EpsilonMOGA
from robur_opt.ga.executor import ProcessPoolExecutor
from robur_opt.ga.genome import flight_genome_bounds
from robur_opt.ga.indicators import hypervolume_2d, igd_plus
from robur_opt.ga.objectives import FlightProblemSpec
from robur_opt.ga.run import RunSettings, evolve
from robur_opt.ga.zdt import EXACT_HYPERVOLUME, ZDT
from robur_opt.models.vehicle import load_vehicle_config


def ours(number: int, evaluations: int, seed: int) -> tuple[np.ndarray, float]:
    problem = ZDT(number)
    start = time.perf_counter()
    ga = EpsilonMOGA(problem.lower, problem.upper, epsilon=[0.002, 0.002], population_size=100, seed=seed)
    while ga.evaluations < evaluations:
        X = ga.ask()
        e = problem.evaluate(X)
        ga.tell(X, e.F, e.violation)
    return ga.archive.arrays(30)[1], time.perf_counter() - start


def pymoo_nsga2(number: int, evaluations: int, seed: int) -> tuple[np.ndarray, float]:
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem

    start = time.perf_counter()
    result = minimize(get_problem(f"zdt{number}", n_var=30), NSGA2(pop_size=100), ("n_eval", evaluations),
                      seed=seed, verbose=False)
    return result.F, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", type=int, default=25000)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--flight-generations", type=int, default=5)
    args = parser.parse_args()
    print(f"{'problem':8s} {'algorithm':22s} {'HV':>8s} {'HV/exact':>9s} {'IGD+':>9s} {'time [s]':>9s}")
    for number in (1, 2, 3):
        front = ZDT(number).exact_front()
        for name, method in (("epsilon-MOGA (ours)", ours), ("pymoo NSGA-II", pymoo_nsga2)):
            runs = [method(number, args.evaluations, seed) for seed in range(1, args.seeds + 1)]
            hv = np.mean([hypervolume_2d(F, (1.1, 1.1)) for F, _ in runs])
            igd = np.mean([igd_plus(F, front) for F, _ in runs])
            wall = np.mean([t for _, t in runs])
            print(f"ZDT{number:<5d} {name:22s} {hv:8.4f} {hv / EXACT_HYPERVOLUME[number]:9.4f} {igd:9.5f} {wall:9.2f}")
    spec = FlightProblemSpec(speed_m_s=10.0)
    lower, upper = flight_genome_bounds(load_vehicle_config())
    executor = ProcessPoolExecutor(spec, workers=2)
    try:
        executor.evaluate(np.tile((lower + upper) / 2, (2, 1)))  # workers build the model and load the code
        settings = RunSettings(population_size=40, generations=args.flight_generations, seed=0)
        result = evolve(executor, lower, upper, settings, log=lambda _: None)
    finally:
        executor.close()
    print(f"flight problem at 10 m/s, population 40, process pool of 2: "
          f"{(result.generations + 1) / result.wall_time_s:.2f} generations/s "
          f"({result.evaluations / result.wall_time_s:.0f} ten-second flights/s)")


if __name__ == "__main__":
    main()
