"""``robur-opt linkage check|plot``: feasibility of mechanism dimensions and theta over a crank revolution."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from robur_opt.cli.checks import finite_number
from robur_opt.errors import UserInputError
from robur_opt.io import output_file, save_figure
from robur_opt.models.linkage import ParallelLinkage
from robur_opt.models.linkage_feasibility import check_design
from robur_opt.models.wing_drive import load_mechanism_config


def _add_dimensions(parser: argparse.ArgumentParser) -> None:
    front = load_mechanism_config()["front"]
    parser.add_argument("--a", type=finite_number, default=front["a_m"], help="wing lever length [m] (default %(default)s)")
    parser.add_argument("--b", type=finite_number, default=front["b_m"], help="crank length [m] (default %(default)s)")
    parser.add_argument("--L", type=finite_number, default=front["L_m"], help="rod length [m] (default %(default)s)")


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``linkage`` subcommand group."""
    parser = subcommands.add_parser("linkage", help="rod-crank parallel mechanism: feasibility and plots")
    actions = parser.add_subparsers(dest="linkage_command", required=True, metavar="ACTION")

    check = actions.add_parser("check", help="feasibility, reachable amplitude, margins, nearest singularity")
    _add_dimensions(check)
    check.add_argument("--theta-max", type=finite_number, default=60.0, help="flapping amplitude [deg] (default 60)")
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.set_defaults(run=run_check)

    plot = actions.add_parser("plot", help="theta over one crank revolution for several half-phases")
    _add_dimensions(plot)
    plot.add_argument("--phi", type=finite_number, nargs="+", default=None, help="half-phases [deg] (default: 5 values)")
    plot.add_argument("--out", type=Path, default=Path("linkage_theta.png"), help="figure file (png/pdf/svg)")
    plot.set_defaults(run=run_plot)


def run_check(args: argparse.Namespace) -> int:
    """Print the feasibility report; exit status 1 when a margin is violated."""
    link = ParallelLinkage(a=args.a, b=args.b, L=args.L)
    if not (0.0 < args.theta_max < 90.0):
        raise UserInputError(f"--theta-max={args.theta_max} deg must lie in (0, 90)")
    report = check_design(link, math.radians(args.theta_max))
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    else:
        print(f"mechanism a = {link.a:g} m, b = {link.b:g} m, L = {link.L:g} m")
        print(f"rod condition L > sqrt(2) b: satisfied (margin {report.rod_condition_margin:.3g})")
        print(f"reachable amplitude: {report.max_amplitude_deg:.2f} deg (half-phase up to {report.max_half_phase_deg:.2f} deg)")
        print(f"amplitude {report.theta_max_deg:.2f} deg needs half-phase {report.half_phase_deg:.2f} deg")
        for name, at in report.margins.items():
            print(f"  min margin {name:15s} {at.margin:+.4f} at alpha = {at.alpha_deg:7.2f} deg")
        print(f"nearest singularity: {report.nearest_singularity}")
        print("dead points (J_alpha = 0) at alpha = +-90 deg: the stroke reversals")
        print(f"feasible: {'yes' if report.feasible else 'NO'}")
    return 0 if report.feasible else 1


def run_plot(args: argparse.Namespace) -> int:
    """Plot theta(alpha) over a revolution for several constant half-phases."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if args.out.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise UserInputError(f"--out {args.out} must end in .png, .pdf or .svg")
    output_file(args.out)
    link = ParallelLinkage(a=args.a, b=args.b, L=args.L)
    phis = args.phi or list(np.linspace(10.0, math.degrees(link.max_half_phase()) - 1.0, 5))
    alpha = np.linspace(-math.pi, math.pi, 721)
    figure, axis = plt.subplots(figsize=(7, 4.5))
    for phi_deg in phis:
        if not 0 < phi_deg <= math.degrees(link.max_half_phase()):
            raise UserInputError(f"--phi={phi_deg} deg must lie in (0, {math.degrees(link.max_half_phase()):.3g}]")
        axis.plot(np.degrees(alpha), np.degrees(link.theta(alpha, math.radians(phi_deg))), label=f"phi = {phi_deg:.1f} deg")
    axis.set_xlabel("mean input angle alpha [deg]")
    axis.set_ylabel("flapping angle theta [deg]")
    axis.set_title(f"a = {link.a * 1e3:.1f} mm, b = {link.b * 1e3:.1f} mm, L = {link.L * 1e3:.1f} mm")
    axis.grid(True, alpha=0.3)
    axis.legend()
    save_figure(args.out, figure, dpi=120, bbox_inches="tight")
    plt.close(figure)
    print(f"wrote {args.out}")
    return 0
