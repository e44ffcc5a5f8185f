"""``robur-opt study``: per speed, run and folding setting, the GA, the polished sinusoid, the free-joint OCP
(and the mechanism in the loop): the power and wingbeat against speed, with the run-to-run spread."""

from __future__ import annotations

import argparse
from pathlib import Path

from robur_opt.cli.checks import finite_number, in_range, speed_list
from robur_opt.cli.evolve import add_ga_arguments, check_budget
from robur_opt.cli.simulate import parse_assignments
from robur_opt.runtime import COMPILE_POLICIES
from robur_opt.config_schema import OCP_SPEED_RANGE_M_S
from robur_opt.errors import UserInputError
from robur_opt.io import RunFolderLock, output_folder
from robur_opt.study.runner import run_study
from robur_opt.study.settings import StudySettings, parse_stages
from robur_opt.study.table import is_answer


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``study`` subcommand."""
    parser = subcommands.add_parser("study", help="GA -> polished sinusoid -> OCP over speeds and seeds: power and "
                                                  "wingbeat against speed, with the run-to-run spread")
    parser.add_argument("--speeds", type=finite_number, nargs="+", default=[6, 8, 10, 12, 16, 20], help="speeds [m/s]")
    parser.add_argument("--runs", type=int, default=4, help="runs (seeds 0..runs-1) per speed (default 4)")
    parser.add_argument("--both-folding", action="store_true",
                        help="run with and without folding and report the power folding saves")
    parser.add_argument("--stages", default="ga,polish,ocp",
                        help="comma-separated prefix of ga,polish,ocp,mechanism (default ga,polish,ocp)")
    parser.add_argument("--horizontality-tolerance", type=finite_number, default=1.0,
                        help="largest horizontality [m] of a GA member the study may pick (default 1.0)")
    parser.add_argument("--polish-members", type=int, default=3,
                        help="GA members per run polished by the best-sinusoid NLP (default 3)")
    parser.add_argument("--ocp-starts", type=int, default=2,
                        help="distinct polished sinusoids the OCP starts from per run (default 2)")
    parser.add_argument("--intervals", type=int, default=25, help="collocation intervals of polish and OCP (default 25)")
    parser.add_argument("--mechanism-intervals", type=int, default=12,
                        help="collocation intervals of the mechanism stage (default 12)")
    parser.add_argument("--compile", choices=COMPILE_POLICIES, default="auto",
                        help="how the OCP's interval functions run (default auto)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (resumed when it holds the study)")
    add_ga_arguments(parser)
    parser.set_defaults(run=run)


def settings_from(args: argparse.Namespace) -> StudySettings:
    """The study's settings from the arguments, each checked against its range."""
    check_budget(args)
    if not 1 <= args.runs <= 1000:
        raise UserInputError(f"--runs={args.runs} must lie in [1, 1000]")
    speed_list(args.speeds, *OCP_SPEED_RANGE_M_S)
    in_range(args.horizontality_tolerance, 1e-6, 1e3, "--horizontality-tolerance", "m")
    for name, value, low, high in (("--polish-members", args.polish_members, 1, 50),
                                   ("--ocp-starts", args.ocp_starts, 1, 20), ("--intervals", args.intervals, 4, 400),
                                   ("--mechanism-intervals", args.mechanism_intervals, 4, 400)):
        if not low <= value <= high:
            raise UserInputError(f"{name}={value} must lie in [{low}, {high}]")
    return StudySettings(
        speeds_m_s=tuple(float(v) for v in args.speeds), runs=args.runs,
        folding_settings=(True, False) if args.both_folding else (not args.no_folding,),
        stages=parse_stages(args.stages), population=args.population, generations=args.generations,
        epsilon=tuple(args.epsilon), horizontality_tolerance_m=args.horizontality_tolerance,
        polish_members=args.polish_members, ocp_starts=args.ocp_starts, intervals=args.intervals,
        mechanism_intervals=args.mechanism_intervals, config_path=str(args.config) if args.config else None,
        overrides=tuple(sorted(parse_assignments(args.overrides, "--set").items())),
        mechanism_check=args.mechanism_check, compile=args.compile)


def run(args: argparse.Namespace) -> int:
    """Run (or resume) the study; exit 4 when a run raised an error (the others are still reported)."""
    settings = settings_from(args)
    output_folder(args.out)
    with RunFolderLock(args.out):
        executor = "dask" if args.dask_address else args.executor   # a cluster's address means: run there
        study = run_study(settings, args.out, executor, args.workers, args.dask_address)
    rows = study["rows"]
    final = settings.stages[-1]
    answered = sum(1 for r in rows if r["stage"] == final and is_answer(r))
    print(f"study: {answered} of {len(settings.tasks())} runs have a {final} answer; "
          f"{study['wall_time_s'] / 60:.1f} min; wrote " + ", ".join(p.name for p in study["paths"]))
    for item in study["spread"]:
        if item["answers"]:
            print(f"  {item['speed_m_s']:5g} m/s {'folding   ' if item['folding'] else 'no folding'} {item['stage']:9s} "
                  f"{item['min_W_per_kg']:7.2f} .. {item['max_W_per_kg']:7.2f} W/kg "
                  f"(spread {100 * item['spread_fraction']:.1f} %, {item['answers']}/{item['runs']} runs)")
    for name, message in study["errors"].items():
        print(f"  run {name} failed: {message}")
    return 4 if study["errors"] else 0
