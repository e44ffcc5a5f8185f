"""``robur-opt evolve``: the epsilon-MOGA over the sinusoidal wingbeat at one speed."""

from __future__ import annotations

import argparse
import platform
from pathlib import Path
from typing import Any

from robur_opt.cli.checks import finite_number, in_range
from robur_opt.cli.simulate import add_config_arguments, parse_assignments
from robur_opt.config_schema import SIMULATION_SPEED_RANGE_M_S
from robur_opt.arguments import ga_budget
from robur_opt.errors import UserInputError
from robur_opt.ga.executor import make_executor
from robur_opt.ga.genome import flight_genome_bounds
from robur_opt.ga.objectives import OBJECTIVE_NAMES, FlightProblemSpec
from robur_opt.ga.outputs import run_files, write_run_outputs
from robur_opt.ga.run import RunResult, RunSettings, evolve
from robur_opt.io import RunFolderLock, output_folder
from robur_opt.models.vehicle import config_fingerprint, load_vehicle_config
from robur_opt.models.wingbeat import GENE_NAMES


def add_ga_arguments(parser: argparse.ArgumentParser) -> None:
    """Budget, epsilons and executor options shared by ``evolve`` and ``study``."""
    add_config_arguments(parser)
    parser.add_argument("--population", type=int, default=40, help="population size, even (default 40)")
    parser.add_argument("--generations", type=int, default=25, help="generations after the first (default 25)")
    parser.add_argument("--no-folding", action="store_true", help="pin the wrist sweep at zero (no folding)")
    parser.add_argument("--mechanism-check", action="store_true",
                        help="infeasible when the linkage cannot produce the wingbeat")
    parser.add_argument("--epsilon", type=finite_number, nargs=2, default=(0.05, 0.5), metavar=("EPS_H_M", "EPS_P_W_PER_KG"),
                        help="archive box size per objective: horizontality [m], power [W/kg] (default 0.05 0.5)")
    parser.add_argument("--executor", choices=("process", "inprocess", "dask"), default="process",
                        help="where batches are evaluated (default: a process pool over the cores)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: the cores)")
    parser.add_argument("--dask-address", default=None, help="scheduler of a running Dask cluster (dask executor)")


def problem_spec(args: argparse.Namespace, speed: float, folding: bool) -> FlightProblemSpec:
    """The picklable problem recipe from the command-line arguments."""
    overrides = tuple(sorted(parse_assignments(args.overrides, "--set").items()))
    return FlightProblemSpec(speed_m_s=float(speed), folding=folding, mechanism_check=args.mechanism_check,
                             config_path=str(args.config) if args.config else None, overrides=overrides)


def check_budget(args: argparse.Namespace) -> None:
    """Reject a budget outside its range, naming the argument."""
    ga_budget(args.population, args.generations, None, ("--population", "--generations", "--epsilon"))
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise UserInputError(f"--workers={args.workers} must lie in [1, 256]")
    if any(e <= 0 for e in args.epsilon):
        raise UserInputError(f"--epsilon={list(args.epsilon)} must be > 0")


def run_one(args: argparse.Namespace, speed: float, seed: int, folding: bool, out: Path, resume: bool,
            log=print, executor=None) -> tuple[RunResult, dict[str, Any]]:
    """One GA run with its outputs written into ``out`` (on ``executor`` if given, else a new one)."""
    spec = problem_spec(args, speed, folding)
    config = load_vehicle_config(spec.config_path, dict(spec.overrides))
    lower, upper = flight_genome_bounds(config, folding)
    settings = RunSettings(population_size=args.population, generations=args.generations, seed=seed,
                           epsilon=tuple(args.epsilon))
    identity = {"speed_m_s": float(speed), "folding": folding, "mechanism_check": args.mechanism_check,
                "config_sha256": config_fingerprint(spec.config_path), "overrides": [list(o) for o in spec.overrides]}
    own = executor is None
    if own:
        executor = make_executor(args.executor, spec, args.workers, args.dask_address)
    else:
        executor.set_factory(spec)
    try:
        result = evolve(executor, lower, upper, settings, checkpoint_folder=out, resume=resume,
                        run_identity=identity, log=log)
    finally:
        if own:
            executor.close()
    metadata = {"seed": seed, "budget": {"population": args.population, "generations": args.generations,
                                         "evaluations": (args.generations + 1) * args.population},
                "speed_m_s": float(speed), "folding": folding, "mechanism_check": args.mechanism_check,
                "epsilons": {"horizontality_m": args.epsilon[0], "specific_power_W_per_kg": args.epsilon[1]},
                "executor": args.executor, "machine": platform.platform(),
                "objectives": list(OBJECTIVE_NAMES),
                "title": f"V = {speed:g} m/s, {'folding' if folding else 'no folding'}, seed {seed}"}
    write_run_outputs(result, out, GENE_NAMES, OBJECTIVE_NAMES, metadata)
    return result, metadata


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``evolve`` subcommand."""
    parser = subcommands.add_parser("evolve", help="epsilon-MOGA over the sinusoidal wingbeat at one speed")
    parser.add_argument("--speed", type=finite_number, required=True, help="target speed [m/s]")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--resume", action="store_true", help="continue the run checkpointed in --out")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the run in --out (removes only the files a run makes there)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (checkpoint, archive, figure)")
    add_ga_arguments(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run and report; exit status 4 when the archive is empty (no feasible wingbeat found)."""
    check_budget(args)
    in_range(args.speed, *SIMULATION_SPEED_RANGE_M_S, "--speed", "m/s")
    if args.resume and args.overwrite:
        raise UserInputError("--resume and --overwrite exclude each other")
    spec = problem_spec(args, args.speed, not args.no_folding)
    load_vehicle_config(spec.config_path, dict(spec.overrides))   # a bad config is refused before any file
    output_folder(args.out)
    with RunFolderLock(args.out):
        existing = run_files(args.out)
        if existing and not (args.resume or args.overwrite):
            raise UserInputError(f"--out {args.out} holds a GA run ({existing[0].name}, ...): continue it with "
                                 "--resume, replace it with --overwrite, or choose another folder")
        if args.overwrite:
            for path in existing:
                path.unlink()
        result, _ = run_one(args, args.speed, args.seed, not args.no_folding, args.out, args.resume)
    print(f"archive of {len(result.archive_F)} members after {result.evaluations} evaluations "
          f"in {result.wall_time_s:.1f} s; wrote {args.out}/archive.csv, archive.json, evaluations.csv, pareto.png")
    return 0 if len(result.archive_F) else 4
