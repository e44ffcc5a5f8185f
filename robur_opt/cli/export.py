"""``robur-opt export``: an OCP solution's wingbeat as position set-points of the four motors.

Output contract: ``FILE.csv`` with ``t_s``, ``u1_rad``, ``u2_rad`` (front mechanism, dihedral), ``u3_rad``,
``u4_rad`` (rear mechanism, shoulder incidence), the speeds ``uN_rad_s``, torques ``uN_N_m``, currents and
electrical powers; ``FILE.json`` beside it with ``period_s``, ``frequency_Hz``, ``front`` and ``rear``
``{a_m, b_m, L_m}``, ``bevel_ratio``, ``feasibility`` (with a boolean ``feasible``) and the source.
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

from robur_opt.cli.checks import finite_number, in_range
from robur_opt.errors import EXIT_REFUSED, UserInputError
from robur_opt.io import FileSet, output_file, read_json, read_npz
from robur_opt.models.linkage import LinkageConfigurationError
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.motor_drive import drive_wingbeat, turns_per_period
from robur_opt.models.wing_drive import WingDrive
from robur_opt.ocp.solution import SOLUTION_FILES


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
    if out.suffix.lower() != ".csv":
        raise UserInputError(f"--out {out} must end in .csv (the JSON sidecar is written beside it with .json)")
    output_file(out)
    sidecar = out.with_suffix(".json")
    inputs = [solution / name for name in SOLUTION_FILES] + ([motor] if motor is not None else [])
    for target in (out, sidecar):
        for source in inputs:
            if target.resolve() == source.resolve():
                raise UserInputError(f"--out {out}: {target.name} would overwrite the input {source}")
    return sidecar


def run(args: argparse.Namespace) -> int:
    """Export; exit 7 (and write nothing) when infeasible, unconverged or unverified without --force."""
    in_range(args.rate, 10, 100000, "--rate", "Hz")
    if not 1 <= args.periods <= 1000:
        raise UserInputError(f"--periods={args.periods} must lie in [1, 1000]")
    sidecar_path = check_paths(args.solution, args.out, args.motor)
    record = read_json(args.solution / "solution.json", "solve output")
    data = read_npz(args.solution / "trajectory.npz", "solve output", ("t", "q", "tau"))
    if not isinstance(record, dict) or not isinstance(record.get("period_s"), (int, float)) \
            or not 0 < record["period_s"] < 100:
        raise UserInputError(f"{args.solution}/solution.json: key period_s must be a period in (0, 100) s")
    t_ocp, q_ocp, tau_ocp = data["t"], data["q"], data["tau"]
    crank_ocp = data.get("drive_coordinates")
    if t_ocp.ndim != 1 or len(t_ocp) < 4 or q_ocp.shape != (len(t_ocp), 4) or tau_ocp.shape != q_ocp.shape \
            or not (np.all(np.isfinite(q_ocp)) and np.all(np.isfinite(tau_ocp)) and np.all(np.diff(t_ocp) > 0)):
        raise UserInputError(f"{args.solution}/trajectory.npz: t, q, tau must be finite, t increasing, q and tau "
                             "n x 4")
    motor = BrushlessMotor.from_config(args.motor)
    period = float(record["period_s"])
    n = max(8, int(round(period * args.rate)))
    t = np.arange(n) * period / n
    q = np.column_stack([np.interp(t, t_ocp, q_ocp[:, k]) for k in range(4)])
    tau = np.column_stack([np.interp(t, t_ocp, tau_ocp[:, k]) for k in range(4)])
    # a mechanism-in-the-loop solution carries its own crank inputs: export those, not a new inverse
    crank = None if crank_ocp is None else np.column_stack([np.interp(t, t_ocp, crank_ocp[:, k]) for k in range(4)])
    drive = WingDrive.from_config()
    if crank is not None and "mechanism_in_the_loop" in record:
        mechanism = record["mechanism_in_the_loop"]
        if (mechanism.get("front"), mechanism.get("rear")) != (drive.front.as_dict(), drive.rear.as_dict()):
            raise UserInputError("the solution was optimised for other mechanism dimensions than mechanism.toml's")
    status_problem = _status_problem(record)
    if status_problem and not args.force:
        return _refuse(f"{args.solution} holds {status_problem}")
    try:
        motors = drive_wingbeat(drive, motor, t, q, tau, period, crank)
    except LinkageConfigurationError as error:
        return _refuse(f"the mechanisms cannot make this wingbeat ({error}): there are no motor angles to write",
                       forceable=False)
    if not motors.report["feasible"] and not args.force:
        return _refuse("the trajectory is infeasible for the mechanism or motors (report above)", motors.report)
    names = list(motors.columns)
    blocks = []
    for k in range(args.periods):
        block = {name: motors.columns[name].copy() for name in names}
        block["t_s"] = block["t_s"] + k * period
        for name in names:   # a revolving crank gains whole turns each period
            if name.endswith("_rad"):
                block[name] = block[name] + k * turns_per_period(motors.columns[name])
        blocks.append(block)
    rows = zip(*[np.concatenate([b[name] for b in blocks]) for name in names])
    sidecar = {
        "period_s": period, "frequency_Hz": 1.0 / period, "rate_Hz": n / period, "periods": args.periods,
        "units": {"t_s": "s", "uN_rad": "rad", "uN_rad_s": "rad/s", "uN_N_m": "N m (gearbox output)",
                  "uN_current_A": "A", "uN_electrical_W": "W"},
        "front": drive.front.as_dict(), "rear": drive.rear.as_dict(), "bevel_ratio": drive.bevel_ratio,
        "feasibility": motors.report, "forced": bool(args.force and (status_problem or not motors.report["feasible"])),
        "source": {"solution": str(args.solution), "status": record.get("status"),
                   "converged": record.get("converged"),
                   "verified": bool(record.get("verification", {}).get("passed")),
                   "crank_inputs": "the solution's own (mechanism in the loop)"
                   if crank is not None else "closed-form inverse kinematics"},
    }
    with FileSet() as files:   # the CSV and its sidecar replace the old pair together, or not at all
        files.write_csv(args.out, names, rows)
        files.write_json(sidecar_path, sidecar)
    if status_problem:
        print(f"robur-opt export: warning: written with --force although {args.solution} holds {status_problem}",
              file=sys.stderr)
    print(f"wrote {args.out} ({len(t) * args.periods} rows) and {sidecar_path}; "
          f"feasible: {motors.report['feasible']}")
    return 0


def _status_problem(record: dict) -> str | None:
    """Why a solve's answer may not be acted on (unconverged or unverified), or None."""
    if not record.get("converged"):
        return f"an unconverged solve (IPOPT status {record.get('status')!r})"
    verification = record.get("verification")
    if not isinstance(verification, dict) or not verification.get("passed"):
        message = verification.get("message", "") if isinstance(verification, dict) else ""
        return "a solve that failed verification" + (f" ({message})" if message else "")
    return None
