"""``robur-opt export``: an OCP solution's wingbeat as position set-points of the four motors.

Output contract: ``FILE.csv`` with ``t_s``, ``u1_rad``, ``u2_rad`` (front mechanism, dihedral), ``u3_rad``,
``u4_rad`` (rear mechanism, shoulder incidence), the speeds ``uN_rad_s``, torques ``uN_N_m``, currents and
electrical powers; ``FILE.json`` beside it with ``period_s``, ``frequency_Hz``, ``front`` and ``rear``
``{a_m, b_m, L_m}``, ``bevel_ratio``, ``feasibility`` (with a boolean ``feasible``) and the source.
Both written atomically; an infeasible trajectory is refused (no file) unless ``--force``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from robur_opt.io import write_csv, write_json
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.motor_drive import drive_wingbeat, turns_per_period
from robur_opt.models.wing_drive import WingDrive


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``export`` subcommand."""
    parser = subcommands.add_parser("export", help="motor-angle set-points of a solved wingbeat (CSV + JSON)")
    parser.add_argument("solution", type=Path, help="a robur-opt solve output folder")
    parser.add_argument("--rate", type=float, default=1000.0, help="set-point rate [Hz] (default 1000)")
    parser.add_argument("--periods", type=int, default=1, help="periods to write (default 1)")
    parser.add_argument("--force", action="store_true", help="write even if the motors or linkage cannot do it")
    parser.add_argument("--motor", type=Path, default=None, help="motor TOML (default: robur_opt/data/motor.toml)")
    parser.add_argument("--out", type=Path, required=True, help="output CSV file (the JSON sidecar beside it)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Export; exit 7 (and write nothing) when infeasible without --force."""
    if not 10 <= args.rate <= 100000:
        raise ValueError(f"--rate={args.rate} Hz must lie in [10, 100000]")
    if not 1 <= args.periods <= 1000:
        raise ValueError(f"--periods={args.periods} must lie in [1, 1000]")
    record_path, trajectory_path = args.solution / "solution.json", args.solution / "trajectory.npz"
    if not record_path.exists() or not trajectory_path.exists():
        raise FileNotFoundError(f"{args.solution} must hold solution.json and trajectory.npz (robur-opt solve)")
    record = json.loads(record_path.read_text())
    with np.load(trajectory_path) as data:
        t_ocp, q_ocp, tau_ocp = data["t"], data["q"], data["tau"]
        crank_ocp = data["drive_coordinates"] if "drive_coordinates" in data else None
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
        if (mechanism["front"], mechanism["rear"]) != (drive.front.as_dict(), drive.rear.as_dict()):
            raise ValueError("the solution was optimised for other mechanism dimensions than mechanism.toml's")
    motors = drive_wingbeat(drive, BrushlessMotor.from_config(args.motor), t, q, tau, period, crank)
    if not motors.report["feasible"] and not args.force:
        print(json.dumps(motors.report, indent=1))
        print(f"robur-opt export: refused: the trajectory is infeasible for the mechanism or motors (see above); "
              f"--force writes it anyway", flush=True)
        return 7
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
    write_csv(args.out, names, rows)
    sidecar = {
        "period_s": period, "frequency_Hz": 1.0 / period, "rate_Hz": n / period, "periods": args.periods,
        "units": {"t_s": "s", "uN_rad": "rad", "uN_rad_s": "rad/s", "uN_N_m": "N m (gearbox output)",
                  "uN_current_A": "A", "uN_electrical_W": "W"},
        "front": drive.front.as_dict(), "rear": drive.rear.as_dict(), "bevel_ratio": drive.bevel_ratio,
        "feasibility": motors.report, "source": {"solution": str(args.solution), "status": record["status"],
                                                 "converged": record["converged"],
                                                 "crank_inputs": "the solution's own (mechanism in the loop)"
                                                 if crank is not None else "closed-form inverse kinematics"},
    }
    write_json(args.out.with_suffix(".json"), sidecar)
    print(f"wrote {args.out} ({len(t) * args.periods} rows) and {args.out.with_suffix('.json')}; "
          f"feasible: {motors.report['feasible']}")
    return 0
