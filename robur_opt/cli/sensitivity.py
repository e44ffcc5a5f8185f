"""``robur-opt sensitivity``: what a solved answer's objective hinges on, as a table and a tornado chart.

The numbers are the solve's own (``solution.json``'s ``sensitivity``, taken at the optimum by the envelope
theorem when the answer verified: :mod:`robur_opt.ocp.sensitivity`); the folder is read as one set, its
digests checked, so an edited or mixed folder is refused.  Writes ``OUT/sensitivity.csv`` (every named
constant, every active bound and, with the mechanism, every motor rating), ``OUT/sensitivity.png`` (the
largest elasticities) and, where the answer's open-loop stability was computed, ``OUT/stability.png`` (its
Floquet multipliers against the unit circle), together.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.io import FileSet, output_folder
from robur_opt.ocp.solve_files import read_solve_set

COLUMNS = ("name", "kind", "unit", "value", "dJ_dp", "dP_dp_W_per_kg", "elasticity", "dP_dp_basis",
           "dP_dp_resolved_W_per_kg")
"""``sensitivity.csv``: ``kind`` is ``constant``, ``bound`` or ``rating``; ``dJ_dp`` the objective's change
per unit of the parameter (its unit per the parameter's; exact), ``dP_dp_W_per_kg`` the specific power's,
``elasticity`` (% per %; empty for a bound), ``dP_dp_basis`` what the specific power's derivative holds (with
the wing free its area is held: :mod:`robur_opt.ocp.sensitivity`), ``dP_dp_resolved_W_per_kg`` the re-solve
check where done (with the wing free, the largest five, the area's own shift counted:
:mod:`robur_opt.ocp.resolve_check`)."""
TORNADO_ROWS = 12


def register(subcommands: argparse._SubParsersAction) -> None:
    parser = subcommands.add_parser("sensitivity", help="what a solved answer's power hinges on (CSV + chart)")
    parser.add_argument("solve_dir", type=Path, help="a robur-opt solve output folder (a verified answer)")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder (not the solve's own: a later solve there would leave these behind)")
    parser.set_defaults(run=run)


def sensitivity_rows(record: dict[str, Any]) -> list[list[Any]]:
    """The table's rows from a record's ``sensitivity``, in :data:`COLUMNS` order."""
    sensitivity = record["sensitivity"]
    rows = [[r["name"], "constant", r["unit"], r["value"], r["dJ_dp"], r["dP_dp_W_per_kg"], r["elasticity"],
             r.get("dP_dp_basis", ""), r.get("dP_dp_resolved_W_per_kg", "")] for r in sensitivity["parameters"]]
    rows += [[r["name"], "bound", "", r["value"], r["dJ_dbound"], r["dP_dbound_W_per_kg"], "", r.get("dP_dp_basis", ""),
              ""] for r in sensitivity.get("active_bounds", [])]
    rows += [[r["name"], "rating", "", r["value"], r["dJ_dp"], r["dP_dp_W_per_kg"], r["elasticity"],
              r.get("dP_dp_basis", ""), ""] for r in sensitivity.get("motor_ratings", [])]
    return rows


def tornado_figure(record: dict[str, Any]) -> Any:
    """The largest elasticities (% of the objective per % of the constant), as horizontal bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = sorted((r for r in sensitivity_rows(record) if r[6] != ""), key=lambda r: -abs(r[6]))[:TORNADO_ROWS]
    figure, axes = plt.subplots(figsize=(7.5, 0.38 * len(rows) + 1.4))
    names, values = [r[0] for r in rows][::-1], [r[6] for r in rows][::-1]
    axes.barh(names, values, color=["tab:red" if v > 0 else "tab:blue" for v in values])
    axes.axvline(0.0, color="black", linewidth=0.8)
    axes.set_xlabel("elasticity of the objective [% per %] (red: more of it costs power)")
    axes.set_title(f"What the answer at {record['speed_m_s']:g} m/s hinges on ({record['objective_name']}, "
                   f"{record['specific_power_W_per_kg']:.2f} W/kg)", fontsize=10)
    figure.subplots_adjust(left=0.42, right=0.97, top=0.88, bottom=0.12)
    return figure


def stability_figure(record: dict[str, Any]) -> Any:
    """The Floquet multipliers in the complex plane with the unit circle (inside: a disturbance along that
    mode dies away from one beat to the next): open loop (the joints as solved; the cyclic x and z apart)
    and, where computed, closed by the beat-to-beat feedback (its cyclic x apart)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stability = record["stability"]
    figure, axes = plt.subplots(figsize=(5.2, 5.0))
    angle = np.linspace(0.0, 2.0 * np.pi, 361)
    axes.plot(np.cos(angle), np.sin(angle), color="0.5", linewidth=1.0, label="unit circle")
    closed = stability.get("closed_loop", {})
    sets = [(stability, False, "o", "tab:blue", "open loop"), (stability, True, "x", "tab:blue", "cyclic (always 1)")]
    if closed.get("computed"):
        sets.insert(1, (closed, False, "s", "tab:green", "beat-to-beat LQR"))
    for record, cyclic, style, colour, label in sets:
        points = [m["multiplier"] for m in record["multipliers"] if m["cyclic"] == cyclic]
        axes.plot([p[0] for p in points], [p[1] for p in points], style, color=colour, markersize=8,
                  fillstyle="none" if record is closed else "full", label=label)
    for mode in stability["multipliers"]:
        if not mode["cyclic"] and mode["modulus"] > 0.05:
            axes.annotate(", ".join(mode["moves"][:2]), mode["multiplier"], textcoords="offset points",
                          xytext=(6, 6), fontsize=8)
    axes.set_aspect("equal")
    axes.set_xlim(-1.3, 1.3)
    axes.set_ylim(-1.3, 1.3)
    axes.set_xlabel("real part")
    axes.set_ylabel("imaginary part")
    verdict = "stable" if stability["stable"] else "unstable"
    title = f"Floquet multipliers a beat: open loop {verdict}, radius {stability['spectral_radius']:.3f}"
    if closed.get("computed"):
        title += f"\nbeat-to-beat feedback: {'stable' if closed['stable'] else 'unstable'}, " \
                 f"radius {closed['spectral_radius']:.3f}"
    axes.set_title(title, fontsize=10)
    axes.legend(loc="lower left", fontsize=8)
    figure.tight_layout()
    return figure


def run(args: argparse.Namespace) -> int:
    solve = read_solve_set(args.solve_dir, "SOLVE_DIR")
    record = solve.record
    if "sensitivity" not in record:
        raise UserInputError(f"{args.solve_dir}: its solution.json has no sensitivity record (only a verified answer "
                             "of this version's robur-opt solve has one: solve it again)")
    out = output_folder(args.out, "--out")
    rows = sensitivity_rows(record)
    with FileSet() as files:
        files.write_csv(out / "sensitivity.csv", COLUMNS, rows)
        files.save_figure(out / "sensitivity.png", tornado_figure(record), dpi=110)
        stable = record.get("stability", {}).get("computed", False)
        if stable:
            files.save_figure(out / "stability.png", stability_figure(record), dpi=110)
    print(f"wrote {out}/sensitivity.csv ({len(rows)} rows), sensitivity.png" + (", stability.png" if stable else ""))
    return 0
