"""``robur-opt ptera-check``: a solved answer's own wingbeat flown through Ptera Software's unsteady vortex
lattice beside the toolkit's aerodynamic models (:mod:`robur_opt.simulation.ptera_comparison`; Ptera is an
optional extra: ``pip install -e ".[ptera]"``).  About a minute a case at the defaults (3 x 4 panels on each
of a wing's panels, two periods); Ptera's time grows about as the square of both.

Writes ``OUT/ptera_check.json`` (every case's means, the ratios to Ptera, Ptera's runs and the geometric
mismatch of the wing it flew) and ``OUT/ptera_check.png`` (lift, horizontal force and motion power over the
period, per case), together; prints the table.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from robur_opt.cli.simulate import add_config_arguments, load_config_from_args
from robur_opt.io import FileSet, output_folder
from robur_opt.simulation.ptera_comparison import PteraCheck, ptera_check

QUANTITIES = (("lift_N", "lift [N]"), ("horizontal_N", "horizontal force, thrust + [N]"),
              ("motion_power_W", "wing motion's power [W]"))


def register(subcommands: argparse._SubParsersAction) -> None:
    parser = subcommands.add_parser("ptera-check", help="fly a solved answer's wingbeat through Ptera's unsteady "
                                                        "vortex lattice beside the toolkit's models")
    parser.add_argument("solve_dir", type=Path, help="a robur-opt solve output folder (a verified answer)")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder (not the solve's own: a later solve there would leave these behind)")
    parser.add_argument("--chordwise", type=int, default=3, help="Ptera's chordwise panels (default 3)")
    parser.add_argument("--spanwise", type=int, default=4, help="Ptera's spanwise panels on each of a wing's two "
                                                               "panels (default 4)")
    parser.add_argument("--cycles", type=int, default=2, help="periods flown; the last is averaged (default 2)")
    parser.add_argument("--inviscid", action="store_true",
                        help="also fly a thin symmetric section on both sides (the like-for-like inviscid case)")
    add_config_arguments(parser)
    parser.set_defaults(run=run)


def check_figure(check: PteraCheck) -> Any:
    """Lift, horizontal force and motion power over the period (rows: the cases), Ptera's averaged cycle
    against each toolkit model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(len(check.cases), 3, figsize=(15, 3.6 * len(check.cases)), squeeze=False)
    for row, case in enumerate(check.cases):
        order = case.ptera.phase.argsort()
        ptera = {"lift_N": case.ptera.lift_N, "horizontal_N": case.ptera.horizontal_N,
                 "motion_power_W": case.ptera.motion_power_W}
        phase = case.wingbeat.t / case.wingbeat.period_s
        for column, (key, label) in enumerate(QUANTITIES):
            axis = axes[row, column]
            axis.plot(case.ptera.phase[order], ptera[key][order], "k-", lw=1.5, label="Ptera (unsteady lattice)")
            for model, series in case.toolkit.items():
                values = {"lift_N": series.lift_N, "horizontal_N": series.horizontal_N,
                          "motion_power_W": series.motion_power_W}[key]
                axis.plot(phase, values, label=f"toolkit: {model}")
            axis.set_title(f"{case.name}: {label}", fontsize=10)
            axis.set_xlabel("phase t / T")
            axis.set_ylabel(label)
            axis.grid(True, alpha=0.3)
            axis.legend(fontsize=7)
    wingbeat = check.cases[0].wingbeat
    figure.suptitle(f"{check.source}: {wingbeat.speed_m_s:g} m/s, {1 / wingbeat.period_s:.2f} Hz, wing "
                    f"{wingbeat.wing_area_m2:.3f} m^2, AR {wingbeat.aspect_ratio:.2f}; the body held at its mean "
                    "pitch, both wings", fontsize=11)
    figure.tight_layout(rect=(0, 0, 1, 0.95))
    return figure


def run(args: argparse.Namespace) -> int:
    out = output_folder(args.out)
    check = ptera_check(args.solve_dir, load_config_from_args(args), args.chordwise, args.spanwise, args.cycles,
                        inviscid=args.inviscid)
    figure = check_figure(check)
    try:
        with FileSet() as files:
            files.write_json(out / "ptera_check.json", check.record())
            files.save_figure(out / "ptera_check.png", figure, dpi=100)
    finally:
        import matplotlib.pyplot as plt

        plt.close(figure)
    print(f"{'case':>22s} {'model':>30s} {'lift [N]':>9s} {'horiz. [N]':>10s} {'power [W]':>9s}  ratios to Ptera")
    for row in check.rows():
        ratios = "" if "lift_N_over_ptera" not in row else (
            f"{row['lift_N_over_ptera']:.2f}, {row['horizontal_N_over_ptera']:.2f}, {row['motion_power_W_over_ptera']:.2f}")
        extra = f"  (beside the wrists: {row['wrist_horizontal_N']:+.3f} N)" if "wrist_horizontal_N" in row else ""
        print(f"{row['case']:>22s} {row['model']:>30s} {row['lift_N']:9.3f} {row['horizontal_N']:10.3f} "
              f"{row['motion_power_W']:9.3f}  {ratios}{extra}")
    mismatch = max(r["geometry_mismatch_m"] for r in check.record()["ptera_runs"].values())
    print(f"Ptera's wing within {mismatch * 1000:.2f} mm of the toolkit's over every step; wrote {out}/ptera_check.json, "
          "ptera_check.png")
    return 0
