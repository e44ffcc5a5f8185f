"""``robur-opt study``: GA runs over several speeds and seeds (and both folding settings), summarised."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from robur_opt.cli.checks import finite_number, in_range, speed_list
from robur_opt.cli.evolve import add_ga_arguments, check_budget, problem_spec, run_one
from robur_opt.errors import UserInputError
from robur_opt.ga.checkpoint import load_checkpoint_meta
from robur_opt.ga.executor import make_executor
from robur_opt.ga.study import best_member, study_row, write_study
from robur_opt.io import RunFolderLock, output_folder


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``study`` subcommand."""
    parser = subcommands.add_parser("study", help="GA runs over speeds and seeds: power and wingbeat against speed")
    parser.add_argument("--speeds", type=finite_number, nargs="+", default=[6, 8, 10, 12, 16, 20], help="speeds [m/s]")
    parser.add_argument("--runs", type=int, default=4, help="runs (seeds 0..runs-1) per speed (default 4)")
    parser.add_argument("--both-folding", action="store_true",
                        help="run with and without folding and report the power folding saves")
    parser.add_argument("--horizontality-tolerance", type=finite_number, default=1.0,
                        help="largest horizontality [m] of a member the study may pick (default 1.0)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    add_ga_arguments(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run (or resume) every GA run of the study, then write the tables and figures."""
    check_budget(args)
    if not 1 <= args.runs <= 1000:
        raise UserInputError(f"--runs={args.runs} must lie in [1, 1000]")
    speed_list(args.speeds, 0.5, 40)
    in_range(args.horizontality_tolerance, 1e-6, 1e3, "--horizontality-tolerance", "m")
    output_folder(args.out)
    with RunFolderLock(args.out):
        return _run_study(args)


def _run_study(args: argparse.Namespace) -> int:
    settings = [True, False] if args.both_folding else [not args.no_folding]
    rows = []
    start = time.perf_counter()
    executor = make_executor(args.executor, problem_spec(args, args.speeds[0], settings[0]), args.workers,
                             args.dask_address)
    try:
        for folding in settings:
            for speed in args.speeds:
                for run_index in range(args.runs):
                    folder = args.out / "runs" / f"v{speed:g}_run{run_index}_{'folding' if folding else 'nofolding'}"
                    log = lambda line, tag=folder.name: print(f"[{tag}] {line}")  # noqa: E731
                    # a finished or killed run continues from its checkpoint (a finished one just reloads)
                    resume = load_checkpoint_meta(folder) is not None
                    result, _ = run_one(args, speed, run_index, folding, folder, resume=resume, log=log,
                                        executor=executor)
                    best = best_member(result.archive_X, result.archive_F, args.horizontality_tolerance)
                    rows.append(study_row(speed, run_index, folding, best))
    finally:
        executor.close()
    metadata = {"speeds_m_s": args.speeds, "runs": args.runs, "folding_settings": settings,
                "horizontality_tolerance_m": args.horizontality_tolerance,
                "budget_per_run": {"population": args.population, "generations": args.generations,
                                   "evaluations": (args.generations + 1) * args.population},
                "wall_time_s": time.perf_counter() - start}
    paths = write_study(args.out, rows, metadata)
    found = sum(1 for r in rows if r[-1])
    print(f"study: {found} of {len(rows)} runs found a member within {args.horizontality_tolerance:g} m; "
          f"{metadata['wall_time_s']:.0f} s; wrote " + ", ".join(p.name for p in paths))
    return 0
