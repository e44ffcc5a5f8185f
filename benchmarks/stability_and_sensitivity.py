"""What each speed's free-joint answer (wing free, N = 25, from the default seed) hinges on and whether it
flies: power, frequency, wing, the open-loop and beat-to-beat (LQR) spectral radii with the slowest modes'
states, the closed loop's re-simulated check, the five largest elasticities and the active bounds' costs;
and the time the records take beside the solve.  The table of docs/study.md.  Then, at ``--check-speed``,
the ten largest envelope-theorem derivatives against central differences of warm re-solves at p +- 1e-3 p.

    python benchmarks/stability_and_sensitivity.py [--speeds 6 8 10 12 16 20] [--N 25] [--check-speed 10]
"""

from __future__ import annotations

import argparse
import time

from robur_opt.models.dynamics import FlightModel, default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.resolve_check import resolved_slopes
from robur_opt.ocp.run import add_answer_records, solve_wingbeat
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings


def slowest(record: dict) -> str:
    mode = next(m for m in record["multipliers"] if not m["cyclic"])
    return f"{mode['modulus']:.3f} ({', '.join(mode['moves'][:3])})"


def check_envelope(model: FlightModel, speed: float, intervals: int) -> None:
    settings, grid = FlightOCPSettings(speed, free_morphology=True), Collocation(intervals)
    solution, record = solve_wingbeat(model, settings, grid, default_seed(model, speed),
                                      IpoptSettings(compile="cached", tol=1e-10), verify_solution=False)
    add_answer_records(solution)
    print(f"\nThe ten largest elasticities at {speed:g} m/s against warm re-solves at p +- 1e-3 p:\n")
    print(f"(the specific power's derivative: {record['sensitivity']['parameters'][0]['dP_dp_basis']})\n")
    print("| constant | value | dJ/dp envelope [W per unit] | dJ/dp re-solves | relative difference | dP/dp reported "
          "[W/kg per unit] | dP/dp re-solves (area free) | relative difference |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for row in record["sensitivity"]["parameters"][:10]:
        slopes = resolved_slopes(solution, [row["name"]]).get(row["name"], {"failed": "not resolvable"})
        if "failed" in slopes:
            print(f"| {row['name']} | {row['value']:.4g} | {row['dJ_dp']:.6g} | {slopes['failed']} |")
            continue
        j_slope, p_slope = slopes["dJ_dp"], slopes["dP_dp_W_per_kg"]
        j_difference = abs(row["dJ_dp"] - j_slope) / max(abs(j_slope), 1e-12)
        p_difference = abs(row["dP_dp_W_per_kg"] - p_slope) / max(abs(p_slope), 1e-12)
        print(f"| {row['name']} | {row['value']:.4g} | {row['dJ_dp']:.6g} | {j_slope:.6g} | {j_difference:.1e} | "
              f"{row['dP_dp_W_per_kg']:.6g} | {p_slope:.6g} | {p_difference:.1e} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[6, 8, 10, 12, 16, 20])
    parser.add_argument("--N", type=int, default=25)
    parser.add_argument("--check-speed", type=float, default=10.0, help="0: no re-solve check")
    args = parser.parse_args()
    model = default_flight_model()
    print("| V [m/s] | W/kg | f [Hz] | S [m^2] | AR | open loop: radius (slowest mode) | beat-to-beat LQR: radius "
          "(slowest mode) | check error | peak command [rad] | largest elasticities | active bounds | solve [s] "
          "| records [s] |")
    print("|" + " --- |" * 13)
    for speed in args.speeds:
        start = time.perf_counter()
        solution, record = solve_wingbeat(model, FlightOCPSettings(speed, free_morphology=True),
                                          Collocation(args.N), default_seed(model, speed),
                                          IpoptSettings(compile="cached"))
        solved = time.perf_counter() - start
        if not record["verification"]["passed"]:
            print(f"| {speed:g} | not verified: {record['verification'].get('message')} |")
            continue
        start = time.perf_counter()
        add_answer_records(solution)
        recorded = time.perf_counter() - start
        stability, sensitivity = record["stability"], record["sensitivity"]
        closed = stability.get("closed_loop", {})
        area, aspect = solution.morphology[:2]
        top = ", ".join(f"{r['name']} {r['elasticity']:+.2f}" for r in sensitivity["parameters"][:5])
        bounds = "; ".join(f"{r['name']} {r['dP_dbound_W_per_kg']:+.3g}" for r in sensitivity["active_bounds"]) or "-"
        open_text = slowest(stability) if stability["computed"] else f"not computed ({stability['reason']})"
        closed_text = (slowest(closed) if closed.get("computed")
                       else f"not computed ({closed.get('reason', 'open loop failed')})")
        check = closed.get("check", {})
        print(f"| {speed:g} | {record['specific_power_W_per_kg']:.2f} | {record['frequency_Hz']:.2f} | {area:.3f} | "
              f"{aspect:.1f} | {open_text} | {closed_text} | {check.get('relative_error', float('nan')):.1e} | "
              f"{check.get('peak_command_rad', float('nan')):.1e} | {top} | {bounds} | {solved:.1f} | "
              f"{recorded:.1f} |", flush=True)
    if args.check_speed:
        check_envelope(model, args.check_speed, args.N)


if __name__ == "__main__":
    main()
