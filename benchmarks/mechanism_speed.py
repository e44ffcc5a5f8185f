"""Wall time of the mechanism-in-the-loop solve at 10 m/s, every crank-mode combination it tries included
(what ``robur-opt solve --speed 10 --mechanism --N 25`` does), with each combination's build, iterations,
solve time, verdict and gear ratios, beside the figure measured before the derived interval functions were
shared between combinations.

    python benchmarks/mechanism_speed.py [--N 25] [--modes revolving oscillating] [--compile auto|never|always]

``auto`` (the default) runs the mechanism in CasADi's virtual machine unless its compiled library is in the
cache (``always`` builds it: about 3 minutes of gcc and 2.2 GB, once).  The combinations run side by side, one
process per core (``ROBUR_OPT_WORKERS=1`` runs them one after the other).
"""

from __future__ import annotations

import argparse
import time

from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_run import solve_mechanism_wingbeat
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings

BEFORE = {25: 464.4}
"""``robur-opt solve --speed 10 --mechanism --N 25`` wall time [s] measured on this machine on 2026-12-16 at
commit 44f9e33 (fixed 10:1 gearing, every combination built from scratch): free joints, then four
combinations of 16 s build and 65 s solve each."""
PREVIOUS = {25: 45.8}
"""The same wall time [s] on 2026-12-20 at commit 0db96bc, before the two rounds and MUMPS's AVX2 BLAS: all
four combinations from the free-joint optimum, side by side, on the casadi wheel's OpenBLAS."""
ONE_AFTER_THE_OTHER = {("compiled", 25): 84.0, ("virtual machine", 25): 218.0}
"""The same wall time [s] with the combinations solved one after the other (2026-12-17, commit 544b383, the
same iterates): what solving them side by side is measured against (``ROBUR_OPT_WORKERS=1`` repeats it)."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--N", type=int, default=25)
    parser.add_argument("--modes", nargs="+", default=["revolving", "oscillating"])
    parser.add_argument("--compile", choices=("never", "cached", "auto", "always"), default="auto")
    args = parser.parse_args()
    model = default_flight_model()
    start = time.perf_counter()
    _, record = solve_mechanism_wingbeat(model, FlightOCPSettings(10.0), Collocation(args.N, 3, "radau"),
                                         default_seed(model, 10.0), ipopt=IpoptSettings(compile=args.compile),
                                         front_modes=tuple(args.modes), rear_modes=tuple(args.modes))
    wall = time.perf_counter() - start
    print(f"{'front':>11s} {'rear':>11s} {'status':>22s} {'iter':>5s} {'solve [s]':>9s} {'verified':>8s} {'W/kg':>7s} "
          f"{'ratios':>13s}  started from; why not")
    for c in record["mechanism_cost"]["combinations"]:
        ratios = f"{c['gear_ratios']['front']:.1f}/{c['gear_ratios']['rear']:.1f}"
        print(f"{c['front']:>11s} {c['rear']:>11s} {c['status']:>22s} {c['iterations']:5d} {c['solve_time_s']:9.1f} "
              f"{str(c['verified']):>8s} {c['specific_power_W_per_kg']:7.2f} {ratios:>13s}  "
              f"{'; '.join([c['started_from'], *(c['why_not_verified'] or [])])}")
    print(f"kept: {record['drive']['front']['crank_mode']}/{record['drive']['rear']['crank_mode']}, "
          f"{record['specific_power_W_per_kg']:.2f} W/kg electrical against "
          f"{record['mechanism_cost']['free_joint_mechanical_specific_power_W_per_kg']:.2f} W/kg free-joint "
          f"mechanical; binding: {', '.join(record['binding_limits']) or 'none'}")
    before = BEFORE.get(args.N)
    library = record["solver"]["interval_functions"]
    print(f"MUMPS's BLAS: {record['solver']['blas']}")
    print(f"wall time N = {args.N} ({library}): {wall:.1f} s" + (f" (before: {before:.1f} s, ratio {before / wall:.2f}x)"
                                                    if before and args.modes == ["revolving", "oscillating"] else ""))
    previous = PREVIOUS.get(args.N)
    if previous and library == "compiled" and args.modes == ["revolving", "oscillating"]:
        print(f"before the rounds and the AVX2 BLAS: {previous:.1f} s, ratio {previous / wall:.2f}x")
    serial = ONE_AFTER_THE_OTHER.get((library, args.N))
    if serial and args.modes == ["revolving", "oscillating"]:
        print(f"one after the other: {serial:.1f} s, ratio {serial / wall:.2f}x; the target: 30 s")


if __name__ == "__main__":
    main()
