"""``robur-opt size``: the lightest catalogue motor (with its optimised gear ratios) that flies each speed.

A thin layer over :func:`robur_opt.sizing.size_drive` (its module docstring holds the output contract):
``OUT/size.csv`` and ``OUT/size.png``, replaced together.  Exit 0 when every speed found a motor, 6 when
some speed found none in the catalogue (the table says which entries were tried and why they failed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from robur_opt.cli.checks import finite_number, speed_list
from robur_opt.errors import EXIT_NOT_VERIFIED, UserInputError
from robur_opt.io import FileSet, output_folder
from robur_opt.models.motor import motor_catalogue
from robur_opt.sizing import SIZE_COLUMNS, SizingSettings, size_drive


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``size`` subcommand."""
    parser = subcommands.add_parser("size", help="lightest catalogue motor (and gear ratios) that flies each speed")
    parser.add_argument("--speeds", type=finite_number, nargs="+", required=True, help="flight speeds [m/s]")
    parser.add_argument("--catalogue", type=Path, default=None,
                        help="motor catalogue TOML (default: the embedded motor_catalogue.toml)")
    parser.add_argument("--N", type=int, default=12, help="collocation intervals of each solve (default 12)")
    parser.add_argument("--crank", choices=("oscillating", "revolving", "auto"), default="oscillating",
                        help="crank modes tried for both mechanisms (auto: both; default oscillating)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Size; exit 6 when a speed found no motor that flies it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = speed_list(args.speeds, 3.0, 25.0)
    if not 4 <= args.N <= 200:
        raise UserInputError(f"--N={args.N} must lie in [4, 200]")
    catalogue = motor_catalogue(args.catalogue)
    out = output_folder(args.out)
    modes = ("oscillating", "revolving") if args.crank == "auto" else (args.crank,)
    rows = size_drive(speeds, catalogue, SizingSettings(intervals=args.N, crank_modes=modes),
                      progress=lambda line: print(line, flush=True))   # from the worker processes too
    figure, axis = plt.subplots(figsize=(7, 4.5))
    for entry in catalogue:
        points = [(r["speed_m_s"], r["electrical_specific_power_W_per_kg"], r["feasible"]) for r in rows
                  if r["motor"] == entry.name]
        if points:
            axis.plot([p[0] for p in points if p[2]], [p[1] for p in points if p[2]], "o", label=f"{entry.name} flies")
            axis.plot([p[0] for p in points if not p[2]], [0.0 for p in points if not p[2]], "x",
                      label=f"{entry.name} cannot")
    axis.set_xlabel("speed [m/s]")
    axis.set_ylabel("electrical specific power [W/kg]")
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=8)
    try:
        with FileSet() as files:
            files.write_csv(out / "size.csv", SIZE_COLUMNS, ([r[c] for c in SIZE_COLUMNS] for r in rows))
            files.save_figure(out / "size.png", figure, dpi=100)
    finally:
        plt.close(figure)
    picked = {r["speed_m_s"]: r for r in rows if r["picked"]}
    for speed in speeds:
        row = picked.get(speed)
        print(f"{speed:g} m/s: " + (f"{row['motor']} at {row['gear_ratio_front']:.1f}:1 front, "
                                   f"{row['gear_ratio_rear']:.1f}:1 rear, "
                                   f"{row['electrical_specific_power_W_per_kg']:.2f} W/kg electrical"
                                   if row else "no catalogue motor flies it"))
    print(f"wrote {out}/size.csv, size.png")
    return 0 if len(picked) == len(speeds) else EXIT_NOT_VERIFIED
