"""``robur-opt export``: an OCP solution's wingbeat as position set-points of the four motors.

Output contract: ``FILE.csv`` with ``t_s``, ``u1_rad``, ``u2_rad`` (front mechanism, dihedral), ``u3_rad``,
``u4_rad`` (rear mechanism, shoulder incidence), the speeds ``uN_rad_s``, torques ``uN_N_m``, currents and
electrical powers; ``FILE.json`` beside it with ``period_s``, ``frequency_Hz``, ``front`` and ``rear``
``{a_m, b_m, L_m}``, ``bevel_ratio``, ``drive`` (``front`` and ``rear`` ``{gear_ratio, a_m, b_m, L_m,
crank_mode}``: a mechanism solve's own), ``feasibility`` (with a boolean ``feasible`` and ``binding_limits``)
and the source.
The pair is replaced together or not at all.  Refused (no file, exit 7, the reason on stderr) unless
``--force``: a trajectory the mechanisms or motors cannot make, and a solve that did not converge or did
not verify.  ``--out`` must end in ``.csv`` and may not name an input (the solve's files, the motor file).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from robur_opt.cli.checks import finite_number
from robur_opt.errors import EXIT_REFUSED, UserInputError
from robur_opt.models.motor import BrushlessMotor
from robur_opt.ocp.answer_status import status_problem
from robur_opt.ocp.solution import SOLUTION_FILES
from robur_opt.ocp.solve_files import read_solve_set
from robur_opt.setpoints import DRIVE_SERIES, SetpointsRefused, check_setpoint_arguments, csv_target, motor_setpoints


CLI_ARGUMENTS = ("--rate", "--periods")
"""How this command names :func:`robur_opt.setpoints.motor_setpoints`'s ``rate_Hz`` and ``periods``."""


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``export`` subcommand."""
    parser = subcommands.add_parser("export", help="motor-angle set-points of a solved wingbeat (CSV + JSON)")
    parser.add_argument("solution", type=Path, help="a robur-opt solve output folder")
    parser.add_argument("--rate", type=finite_number, default=1000.0, help="set-point rate [Hz] (default 1000)")
    parser.add_argument("--periods", type=int, default=1, help="periods to write (default 1)")
    parser.add_argument("--force", action="store_true", help="write even if the motors or linkage cannot do it")
    parser.add_argument("--motor", type=Path, default=None, help="motor TOML (default: robur_opt/data/motor.toml)")
    parser.add_argument("--out", type=Path, required=True, help="output CSV file (the JSON sidecar beside it)")
    parser.set_defaults(run=run)


def _refuse(reason: str, report: dict | None = None, forceable: bool = True) -> int:
    """Print why the set-points are refused (on stderr) and return the refusal exit code."""
    if report is not None:
        print(json.dumps(report, indent=1), file=sys.stderr)
    print(f"robur-opt export: refused: {reason}" + ("; --force writes it anyway" if forceable else ""),
          file=sys.stderr)
    return EXIT_REFUSED


def check_paths(solution: Path, out: Path, motor: Path | None) -> Path:
    """The sidecar path; refuses an ``--out`` that would collide with its own sidecar or with an input."""
    csv_target(out, "--out")
    sidecar = out.with_suffix(".json")
    inputs = [solution / name for name in SOLUTION_FILES] + ([motor] if motor is not None else [])
    for target in (out, sidecar):
        for source in inputs:
            if target.resolve() == source.resolve():
                raise UserInputError(f"--out {out}: {target.name} would overwrite the input {source}")
    return sidecar


def run(args: argparse.Namespace) -> int:
    """Export; exit 7 (and write nothing) when infeasible, unconverged or unverified without --force."""
    check_setpoint_arguments(args.rate, args.periods, CLI_ARGUMENTS)
    sidecar_path = check_paths(args.solution, args.out, args.motor)
    solve = read_solve_set(args.solution, "solve output")
    record, data = solve.record, solve.trajectory
    series = {name: data[name] for name in ("t", "q", "tau")}
    for name in DRIVE_SERIES:
        if name in data:
            if data[name].shape != data["q"].shape or not np.all(np.isfinite(data[name])):
                raise UserInputError(f"{args.solution}/trajectory.npz: {name} must be finite, n x 4")
            series[name] = data[name]
    motor = BrushlessMotor.from_config(args.motor)
    try:
        setpoints = motor_setpoints(record, series, args.rate, args.periods, motor, force=args.force,
                                    source=str(args.solution), arguments=CLI_ARGUMENTS)
    except SetpointsRefused as refusal:
        return _refuse(refusal.reason + (" (report above)" if refusal.report else ""), refusal.report,
                       refusal.forceable)
    setpoints.write(args.out)
    if setpoints.forced_over and status_problem(record):
        print(f"robur-opt export: warning: written with --force although {args.solution} holds "
              f"{status_problem(record)}", file=sys.stderr)
    print(f"wrote {args.out} ({len(setpoints.columns['t_s'])} rows) and {sidecar_path}; "
          f"feasible: {setpoints.feasible}")
    return 0
