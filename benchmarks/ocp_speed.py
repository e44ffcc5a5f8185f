"""Build time, IPOPT iterations and solve time of the periodic OCP at 10 m/s, cold from a seed and
warm-started from its own solution, for several N; the mechanism-in-the-loop problem; and the time of a
continuation sweep over speed.  Each in CasADi's virtual machine and compiled (the first compiled build of
a problem kind includes gcc when the cache misses: about 40 s for free joints, minutes for the mechanism).

    python benchmarks/ocp_speed.py [--N 25 50 100] [--mechanism-N 12] [--compile never always]
                                   [--seed-from EVOLVE_DIR] [--sweep-speeds 6 8 10 12 16 20]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_run import seed_from_solution
from robur_opt.ocp.mechanism_settings import MechanismSettings
from robur_opt.ocp.modes.mechanism import MechanismDrive
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
from robur_opt.ocp.run import NOT_YET_VERIFIED, solve_ocp, solve_wingbeat
from robur_opt.ocp.seed import default_seed, seed_from_archive
from robur_opt.ocp.solver import IpoptSettings


def verified(record: dict) -> str:
    """The verification column: passed or failed, or ``skipped`` for a solve made without it (the warm
    re-solves: their answer is the cold one's, verified above)."""
    if record["verification"].get("message") == NOT_YET_VERIFIED:
        return "skipped"
    return "passed" if record["verification"]["passed"] else "FAILED"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--N", type=int, nargs="+", default=[25, 50, 100])
    parser.add_argument("--seed-from", type=Path, default=None)
    parser.add_argument("--sweep-speeds", type=float, nargs="*", default=[6, 8, 10, 12, 16, 20])
    parser.add_argument("--mechanism-N", type=int, nargs="*", default=[12],
                        help="also time the mechanism-in-the-loop problem (oscillating cranks) at these N")
    parser.add_argument("--compile", nargs="+", choices=("never", "cached", "auto", "always"), default=["never", "always"],
                        help="how the interval functions run; the first 'always' build includes the compilation "
                             "when the cache misses")
    args = parser.parse_args()
    model = default_flight_model()
    seed = seed_from_archive(model, args.seed_from, "min-power", 10.0) if args.seed_from else default_seed(model, 10.0)
    print(f"seed: {seed.source}, {seed.specific_power_W_per_kg:.2f} W/kg")
    print(f"{'functions':>9s} {'N':>4s} {'start':>6s} {'status':>22s} {'iter':>5s} {'build [s]':>10s} "
          f"{'solve [s]':>10s} {'ms/iter':>8s} {'W/kg':>8s} {'verified':>9s}")
    for compile_policy in args.compile:
        ipopt = IpoptSettings(compile=compile_policy)
        for n in args.N:
            settings = FlightOCPSettings(10.0)
            solution, record = solve_wingbeat(model, settings, Collocation(n, 3, "radau"), seed, ipopt)
            warm = {"w": solution.result.w, "lam_g": solution.result.lam_g, "lam_x": solution.result.lam_x}
            _, warm_record = solve_wingbeat(model, settings, Collocation(n, 3, "radau"), seed, ipopt, warm,
                                            verify_solution=False)
            for label, r in (("cold", record), ("warm", warm_record)):
                per = 1000 * r["solve_time_s"] / max(r["iterations"], 1)
                print(f"{compile_policy:>9s} {n:4d} {label:>6s} {r['status']:>22s} {r['iterations']:5d} "
                      f"{r['build_time_s']:10.1f} {r['solve_time_s']:10.1f} {per:8.1f} "
                      f"{r['specific_power_W_per_kg']:8.3f} {verified(r):>9s}", flush=True)
    for n in args.mechanism_N:
        free, _ = solve_wingbeat(model, FlightOCPSettings(10.0), Collocation(n, 3, "radau"), seed, IpoptSettings())
        for compile_policy in args.compile:
            mode = MechanismDrive(model, FlightOCPSettings(10.0), seed_from_solution(free),
                                  MechanismSettings(front_crank="oscillating", rear_crank="oscillating"),
                                  free.coordinates)
            ocp = PeriodicFlightOCP.of(mode, Collocation(n, 3, "radau"))
            _, r = solve_ocp(ocp, IpoptSettings(compile=compile_policy))
            per = 1000 * r["solve_time_s"] / max(r["iterations"], 1)
            print(f"mechanism {compile_policy:>9s} {n:4d} {r['status']:>22s} {r['iterations']:5d} "
                  f"{r['build_time_s']:10.1f} {r['solve_time_s']:10.1f} {per:8.1f} "
                  f"{r['specific_power_W_per_kg']:8.3f} {verified(r):>9s}", flush=True)
    if args.sweep_speeds:
        start = time.perf_counter()
        warm = None
        for speed in sorted(args.sweep_speeds):
            solution, record = solve_wingbeat(model, FlightOCPSettings(speed), Collocation(25, 3, "radau"), seed,
                                              IpoptSettings(compile=args.compile[-1]), warm, verify_solution=False)
            warm = {"w": solution.result.w, "lam_g": solution.result.lam_g, "lam_x": solution.result.lam_x} \
                if record["converged"] else None
            print(f"  sweep v = {speed:g} m/s: {record['status']}, {record['iterations']} iterations, "
                  f"{record['specific_power_W_per_kg']:.2f} W/kg")
        print(f"continuation sweep over {len(args.sweep_speeds)} speeds (N = 25): {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
