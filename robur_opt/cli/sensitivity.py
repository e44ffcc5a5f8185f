"""``robur-opt sensitivity``: what a solved answer's objective hinges on, as a table and a tornado chart.

The numbers are the solve's own (``solution.json``'s ``sensitivity``, taken at the optimum by the envelope
theorem when the answer verified: :mod:`robur_opt.ocp.sensitivity`); the folder is read as one set, its
digests checked, so an edited or mixed folder is refused.  Writes ``OUT/sensitivity.csv`` (every named
constant, every active bound and, with the mechanism, every motor rating) and ``OUT/sensitivity.png`` (the
largest elasticities), together.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from robur_opt.errors import UserInputError
from robur_opt.io import FileSet, output_folder
from robur_opt.ocp.solve_files import read_solve_set

COLUMNS = ("name", "kind", "unit", "value", "dJ_dp", "dP_dp_W_per_kg", "elasticity")
"""``sensitivity.csv``: ``kind`` is ``constant``, ``bound`` or ``rating``; ``dJ_dp`` the objective's change
per unit of the parameter (its unit per the parameter's), ``dP_dp_W_per_kg`` the specific power's,
``elasticity`` (% per %; empty for a bound)."""
TORNADO_ROWS = 12


def register(subcommands: argparse._SubParsersAction) -> None:
    parser = subcommands.add_parser("sensitivity", help="what a solved answer's power hinges on (CSV + chart)")
    parser.add_argument("solve_dir", type=Path, help="a robur-opt solve output folder (a verified answer)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: SOLVE_DIR)")
    parser.set_defaults(run=run)


def sensitivity_rows(record: dict[str, Any]) -> list[list[Any]]:
    """The table's rows from a record's ``sensitivity``, in :data:`COLUMNS` order."""
    sensitivity = record["sensitivity"]
    rows = [[r["name"], "constant", r["unit"], r["value"], r["dJ_dp"], r["dP_dp_W_per_kg"], r["elasticity"]]
            for r in sensitivity["parameters"]]
    rows += [[r["name"], "bound", "", r["value"], r["dJ_dbound"], r["dP_dbound_W_per_kg"], ""]
             for r in sensitivity.get("active_bounds", [])]
    rows += [[r["name"], "rating", "", r["value"], r["dJ_dp"], r["dP_dp_W_per_kg"], r["elasticity"]]
             for r in sensitivity.get("motor_ratings", [])]
    return rows


def tornado_figure(record: dict[str, Any]) -> Any:
    """The largest elasticities (% of the objective per % of the constant), as horizontal bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = sorted((r for r in sensitivity_rows(record) if r[-1] != ""), key=lambda r: -abs(r[-1]))[:TORNADO_ROWS]
    figure, axes = plt.subplots(figsize=(7.5, 0.38 * len(rows) + 1.4))
    names, values = [r[0] for r in rows][::-1], [r[-1] for r in rows][::-1]
    axes.barh(names, values, color=["tab:red" if v > 0 else "tab:blue" for v in values])
    axes.axvline(0.0, color="black", linewidth=0.8)
    axes.set_xlabel("elasticity of the objective [% per %] (red: more of it costs power)")
    axes.set_title(f"What the answer at {record['speed_m_s']:g} m/s hinges on ({record['objective_name']}, "
                   f"{record['specific_power_W_per_kg']:.2f} W/kg)", fontsize=10)
    figure.subplots_adjust(left=0.42, right=0.97, top=0.88, bottom=0.12)
    return figure


def run(args: argparse.Namespace) -> int:
    solve = read_solve_set(args.solve_dir, "SOLVE_DIR")
    record = solve.record
    if "sensitivity" not in record:
        raise UserInputError(f"{args.solve_dir}: its solution.json has no sensitivity record (only a verified answer "
                             "of this version's robur-opt solve has one: solve it again)")
    out = output_folder(args.out or args.solve_dir, "--out")
    rows = sensitivity_rows(record)
    with FileSet() as files:
        files.write_csv(out / "sensitivity.csv", COLUMNS, rows)
        files.save_figure(out / "sensitivity.png", tornado_figure(record), dpi=110)
    print(f"wrote {out}/sensitivity.csv ({len(rows)} rows), sensitivity.png")
    return 0
