"""Reproducibility and wall time of the whole study: 6 speeds x 4 runs x both folding settings, stages ga,
polish, ocp (``robur-opt study --speeds 6 8 10 12 16 20 --runs 4 --both-folding``), then the spread table
per speed and stage against the targets (polished sinusoid within 5 % over the runs, OCP within 3 %, every
run a verified answer), the folding saving beside the run-to-run spread, and the time against 30 minutes.

    python benchmarks/study_spread.py [--out DIR] [--speeds ...] [--runs 4] [--stages ga,polish,ocp]
                                      [--population 40] [--generations 25] [--polish-members 3] [--ocp-starts 2]

The study folder (default ``benchmarks/out/study``) is resumed when run again: delete it to time a cold run.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from robur_opt.study.runner import run_study
from robur_opt.study.settings import StudySettings, parse_stages

TARGET_SPREAD = {"sinusoid": 0.05, "ocp": 0.03}
TARGET_WALL_S = 30 * 60
BEFORE = {"ga_spread_at_10_m_s": 32.3 / 20.1 - 1, "ga_spread_at_12_m_s": 54.9 / 24.2 - 1}
"""Run-to-run spread of the GA-only study measured on main before the stages (issue 12): two runs at one
speed 2.3x apart; 6 of 18 runs found no member within 1 m of level flight."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "out" / "study")
    parser.add_argument("--speeds", type=float, nargs="+", default=[6, 8, 10, 12, 16, 20])
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--one-folding", action="store_true", help="folding only (default: both settings)")
    parser.add_argument("--stages", default="ga,polish,ocp")
    parser.add_argument("--population", type=int, default=40)
    parser.add_argument("--generations", type=int, default=25)
    parser.add_argument("--polish-members", type=int, default=3)
    parser.add_argument("--ocp-starts", type=int, default=2)
    parser.add_argument("--executor", default="process")
    args = parser.parse_args()
    settings = StudySettings(tuple(args.speeds), args.runs, (True,) if args.one_folding else (True, False),
                             parse_stages(args.stages), args.population, args.generations,
                             polish_members=args.polish_members, ocp_starts=args.ocp_starts)
    start = time.perf_counter()
    study = run_study(settings, args.out, args.executor, progress=lambda line: print(line, flush=True))
    wall = time.perf_counter() - start
    print(f"\nspread over {args.runs} runs (spread = max / min - 1 of the verified answers)")
    print(f"{'speed':>6} {'folding':>8} {'stage':>9} {'answers':>8} {'min W/kg':>9} {'max W/kg':>9} {'spread':>8} "
          f"{'target':>7} {'met':>4}")
    met_all = True
    for item in study["spread"]:
        target = TARGET_SPREAD.get(item["stage"])
        complete = item["answers"] == item["runs"]
        met = None if target is None else complete and item["spread_fraction"] <= target
        met_all &= met is not False
        print(f"{item['speed_m_s']:6g} {str(item['folding']):>8} {item['stage']:>9} "
              f"{item['answers']:>4}/{item['runs']:<3} {item['min_W_per_kg']:9.2f} {item['max_W_per_kg']:9.2f} "
              f"{100 * item['spread_fraction']:7.1f}% {'' if target is None else f'{100 * target:.0f}%':>7} "
              f"{'' if met is None else ('yes' if met else 'NO'):>4}")
    if study["folding_savings"]:
        print("\nwhat folding saves (best run with folding against best run without), beside the run-to-run range")
        print(f"{'speed':>6} {'stage':>9} {'fold':>7} {'no fold':>8} {'saved':>7} {'saved %':>8} {'range f':>8} "
              f"{'range nf':>9} {'beyond range':>13}")
        for item in study["folding_savings"]:
            if not math.isfinite(item["saved_W_per_kg"]):
                continue
            print(f"{item['speed_m_s']:6g} {item['stage']:>9} {item['best_power_folding_W_per_kg']:7.2f} "
                  f"{item['best_power_no_folding_W_per_kg']:8.2f} {item['saved_W_per_kg']:7.2f} "
                  f"{100 * item['saved_fraction']:7.1f}% {item['spread_folding_W_per_kg']:8.2f} "
                  f"{item['spread_no_folding_W_per_kg']:9.2f} {'yes' if item['saving_exceeds_spread'] else 'no':>13}")
    print("\ncompute time per stage, summed over the runs: " +
          ", ".join(f"{stage} {seconds / 60:.1f} min" for stage, seconds in study["stage_wall_time_s"].items()))
    print(f"\nwall time {wall / 60:.1f} min (target {TARGET_WALL_S / 60:.0f} min: "
          f"{'met' if wall <= TARGET_WALL_S else 'NOT met'}; a resumed run counts only what it computed)")
    print(f"spread targets {'met' if met_all else 'NOT met'}; errors: {study['errors'] or 'none'}")
    print(f"before the stages (GA only): run-to-run spread {100 * BEFORE['ga_spread_at_10_m_s']:.0f} % at 10 m/s, "
          f"{100 * BEFORE['ga_spread_at_12_m_s']:.0f} % at 12 m/s")


if __name__ == "__main__":
    main()
