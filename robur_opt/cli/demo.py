"""``robur-opt demo``: GA -> OCP -> mechanism in the loop -> motor set-points on the embedded defaults, in
under two minutes.

1. a small epsilon-MOGA run over the sinusoidal wingbeat at the demo speed (ten-second flights);
2. the periodic minimum-power OCP (free joints) seeded from its lowest-power member within 1 m of level
   flight, verified by re-simulation (``ocp/``);
3. the mechanism-in-the-loop OCP started from that optimum: the linkage makes dihedral and shoulder
   incidence, the motors' limits are constraints, the gear ratios are chosen, the electrical power is the
   objective (``mechanism/``; both cranks oscillating, the combination that verifies at coarse grids; ``solve
   --mechanism`` tries the others);
4. ``motor_angles.csv`` (+ ``motor_angles.json``): the export of that answer (``robur-opt export
   DEMO/mechanism`` writes the same), written only when the motors can make it; ``demo.json`` with its
   feasibility, and ``demo.png``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from robur_opt.cli.checks import finite_number
from robur_opt.errors import EXIT_NOT_VERIFIED, EXIT_REFUSED, EXIT_SOLVE_FAILED, UserInputError
from robur_opt.ga.executor import InProcessExecutor
from robur_opt.ga.genome import flight_genome_bounds
from robur_opt.ga.objectives import OBJECTIVE_NAMES, FlightProblemSpec
from robur_opt.ga.outputs import write_run_outputs
from robur_opt.ga.run import RunSettings, evolve
from robur_opt.io import FileSet, RunFolderLock, output_folder, write_json
from robur_opt.models.dynamics import default_flight_model
from robur_opt.models.wingbeat import GENE_NAMES
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_report import what_widens
from robur_opt.ocp.mechanism_run import solve_mechanism_wingbeat
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.answer_status import is_verified, status_problem
from robur_opt.pipeline import GARun
from robur_opt.setpoints import SetpointsRefused, check_setpoint_arguments, motor_setpoints


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = subcommands.add_parser("demo", help="GA -> OCP -> mechanism in the loop -> motor set-points on the "
                                                 "embedded defaults")
    parser.add_argument("--out", type=Path, default=Path("robur_demo"), help="output folder (default robur_demo)")
    parser.add_argument("--speed", type=finite_number, default=10.0, help="flight speed [m/s] (default 10)")
    parser.add_argument("--population", type=int, default=16, help="GA population (default 16)")
    parser.add_argument("--generations", type=int, default=6, help="GA generations (default 6)")
    parser.add_argument("--N", type=int, default=20, help="free-joint OCP collocation intervals (default 20)")
    parser.add_argument("--mechanism-N", type=int, default=12,
                        help="mechanism-in-the-loop OCP collocation intervals (default 12)")
    parser.add_argument("--rate", type=finite_number, default=1000.0, help="set-point rate [Hz] (default 1000)")
    parser.add_argument("--overwrite", action="store_true",
                        help="run in a folder that holds files an earlier demo did not make, replacing the demo's "
                             "own files there (ga/, ocp/, mechanism/, demo.*, motor_angles.*)")
    parser.set_defaults(run=run)


DEMO_MARKER = ".robur-opt-demo"
"""The file a demo leaves in its folder, first of all, so that a later demo knows the folder as a demo's."""


def claim_folder(out: Path, overwrite: bool) -> None:
    """Refuse a folder that holds files no demo made (a user's own GA run or solve would be replaced), unless
    ``overwrite``; then mark it as a demo's."""
    foreign = sorted(p.name for p in out.iterdir() if p.name not in (RunFolderLock.NAME, DEMO_MARKER))
    if foreign and not (out / DEMO_MARKER).exists() and not overwrite:
        raise UserInputError(f"--out {out} holds files an earlier demo did not make ({', '.join(foreign[:3])}"
                             f"{', ...' if len(foreign) > 3 else ''}): choose an empty or new folder, or give "
                             "--overwrite to replace the demo's files there")
    write_json(out / DEMO_MARKER, {"made_by": "robur-opt demo"})


def run(args: argparse.Namespace) -> int:
    """Run the demo; exit 5 if an OCP failed, 6 if an answer did not verify, 7 if the motors cannot make it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not 4 <= args.population <= 200 or args.population % 2:
        raise UserInputError(f"--population={args.population} must be even and in [4, 200]")
    if not 0 <= args.generations <= 100 or not 4 <= args.N <= 200 or not 4 <= args.mechanism_N <= 200 \
            or not 3 <= args.speed <= 25:
        raise UserInputError("--generations in [0, 100], --N and --mechanism-N in [4, 200] and --speed in "
                             "[3, 25] m/s")
    check_setpoint_arguments(args.rate, 1, ("--rate", "--periods"))
    out = output_folder(args.out)
    with RunFolderLock(out):
        claim_folder(out, args.overwrite)
        return _run_demo(args, out, plt)


def _run_demo(args: argparse.Namespace, out: Path, plt) -> int:
    start = time.perf_counter()
    ga_folder = out / "ga"
    spec = FlightProblemSpec(speed_m_s=args.speed, threads=2)
    executor = InProcessExecutor(spec)
    lower, upper = flight_genome_bounds(executor.problem.config)
    result = evolve(executor, lower, upper, RunSettings(population_size=args.population, generations=args.generations,
                                                        seed=0), checkpoint_folder=ga_folder, log=lambda _: None)
    write_run_outputs(result, ga_folder, GENE_NAMES, OBJECTIVE_NAMES,
                      {"seed": 0, "speed_m_s": args.speed, "folding": True, "title": "demo GA"})
    ga_time = time.perf_counter() - start
    model = default_flight_model()
    seed = GARun(result, args.speed, True, model).seed("min-power")   # in memory: the files are for the user
    settings = FlightOCPSettings(args.speed)
    solution, record = solve_wingbeat(model, settings, Collocation(args.N, 3, "radau"), seed, out=out / "ocp")
    summary = {
        "speed_m_s": args.speed, "ga": {"evaluations": result.evaluations, "archive_size": len(result.archive_F),
                                        "seed": record["seed"], "wall_time_s": ga_time},
        "ocp": {k: record[k] for k in RECORD_SUMMARY},
    }
    if not is_verified(record):
        return _stop(summary, out, start, f"the free-joint OCP holds {status_problem(record)}",
                     EXIT_SOLVE_FAILED if not record["converged"] else EXIT_NOT_VERIFIED)
    drive, drive_record = solve_mechanism_wingbeat(
        model, settings, Collocation(args.mechanism_N, 3, "radau"), seed, out=out / "mechanism",
        front_modes=("oscillating",), rear_modes=("oscillating",), free_joint=(solution, record))
    summary["mechanism"] = {k: drive_record[k] for k in RECORD_SUMMARY + ("drive", "binding_limits",
                                                                          "electrical_specific_power_W_per_kg")}
    summary["mechanism"]["electrical_over_free_joint_mechanical"] = \
        drive_record["mechanism_cost"]["electrical_over_free_joint_mechanical"]
    if not is_verified(drive_record):
        return _stop(summary, out, start, f"the mechanism-in-the-loop OCP holds {status_problem(drive_record)}",
                     EXIT_SOLVE_FAILED if not drive_record["converged"] else EXIT_NOT_VERIFIED)
    try:
        setpoints = motor_setpoints(drive_record, drive.dense, args.rate, source=str(out / "mechanism"))
    except SetpointsRefused as refusal:
        summary["motor_setpoints"] = {"written": False, "refused": refusal.reason,
                                      "feasibility": refusal.report}
        return _stop(summary, out, start, f"motor set-points refused: {refusal.reason}", EXIT_REFUSED)
    summary["motor_setpoints"] = {"written": True, "file": "motor_angles.csv", "rate_Hz": setpoints.sidecar["rate_Hz"],
                                  "feasible": setpoints.feasible,
                                  "binding_limits": setpoints.sidecar["feasibility"]["binding_limits"],
                                  "source": setpoints.sidecar["source"]}
    summary["wall_time_s"] = time.perf_counter() - start
    columns = setpoints.columns
    figure, axes = plt.subplots(2, 2, figsize=(12, 8))
    axes[0, 0].scatter(result.records["rec_F"][:, 0], result.records["rec_F"][:, 1], s=5, c="0.7", label="evaluated")
    axes[0, 0].plot(result.archive_F[:, 0], result.archive_F[:, 1], "o-", color="C3", label="GA archive")
    axes[0, 0].axhline(record["specific_power_W_per_kg"], color="C0", label="OCP optimum (level, periodic)")
    axes[0, 0].set_xlabel("horizontality [m]")
    axes[0, 0].set_ylabel("specific power [W/kg]")
    axes[0, 0].set_xlim(0, max(5.0, float(np.max(result.archive_F[:, 0])) * 1.1))
    axes[0, 0].set_ylim(0, float(np.max(result.archive_F[:, 1])) * 1.2)
    axes[0, 0].legend(fontsize=8)
    tr = solution.dense
    phase = tr["t"] / solution.period_s
    for k, name in enumerate(("dihedral", "shoulder incidence", "wrist sweep", "wrist incidence")):
        line, = axes[0, 1].plot(phase, np.degrees(tr["q"][:, k]), label=f"{name} (free joints)")
        axes[0, 1].plot(drive.dense["t"] / drive.period_s, np.degrees(drive.dense["q"][:, k]), "--",
                        color=line.get_color(), label=f"{name} (mechanism)")
    axes[0, 1].set_xlabel("phase t / T")
    axes[0, 1].set_ylabel("joint angle [deg]")
    axes[0, 1].legend(fontsize=8)
    axes[1, 0].plot(phase, tr["power_abs_W"], label="free joints: sum |tau qdot|, both wings")
    electrical = np.sum(np.maximum(drive.dense["motor_electrical_W"], 0.0), axis=1)
    axes[1, 0].plot(drive.dense["t"] / drive.period_s, electrical,
                    label="mechanism: motors' electrical power (no regeneration)")
    axes[1, 0].set_xlabel("phase t / T")
    axes[1, 0].set_ylabel("power [W]")
    axes[1, 0].legend(fontsize=8)
    for k, mechanism in ((1, "front"), (2, "front"), (3, "rear"), (4, "rear")):
        axes[1, 1].plot(columns["t_s"] / drive.period_s, np.degrees(np.unwrap(columns[f"u{k}_rad"])),
                        label=f"u{k} ({mechanism} mechanism) [deg]")
    axes[1, 1].set_xlabel("phase t / T")
    axes[1, 1].set_ylabel("motor angle [deg]")
    axes[1, 1].legend(fontsize=8)
    for axis in axes.ravel():
        axis.grid(True, alpha=0.3)
    figure.suptitle(f"robur-opt demo at {args.speed:g} m/s: GA seed {seed.specific_power_W_per_kg:.1f} W/kg -> OCP "
                    f"{record['specific_power_W_per_kg']:.1f} W/kg mechanical at {record['frequency_Hz']:.2f} Hz\n"
                    f"-> mechanism {drive_record['specific_power_W_per_kg']:.1f} W/kg electrical at "
                    f"{drive_record['frequency_Hz']:.2f} Hz (verified, within the motor limits)", fontsize=11)
    figure.tight_layout(rect=(0, 0, 1, 0.94))   # the two-line title stays inside the figure
    try:
        with FileSet() as files:
            setpoints.stage(files, out / "motor_angles.csv")
            files.save_figure(out / "demo.png", figure, dpi=100)
            files.write_json(out / "demo.json", summary)
    finally:
        plt.close(figure)
    ratios = ", ".join(f"{name} {d['crank_mode']} {d['gear_ratio']:.1f}:1" for name, d in drive_record["drive"].items())
    for limit in drive_record["binding_limits"]:   # what holds the answer, and what would widen it
        print(f"binding: {what_widens(limit)}")
    print(f"GA: {result.evaluations} flights in {ga_time:.0f} s, seed {seed.specific_power_W_per_kg:.2f} W/kg; "
          f"OCP: {record['specific_power_W_per_kg']:.2f} W/kg mechanical at {record['frequency_Hz']:.2f} Hz; "
          f"mechanism: {drive_record['specific_power_W_per_kg']:.2f} W/kg electrical ({ratios}; binding: "
          f"{', '.join(drive_record['binding_limits']) or 'none'}); {summary['wall_time_s']:.0f} s in all")
    print(f"wrote {out}/demo.json, demo.png, motor_angles.csv (+ .json: feasible), ga/, ocp/, mechanism/")
    return 0


RECORD_SUMMARY = ("status", "converged", "iterations", "build_time_s", "solve_time_s", "frequency_Hz",
                  "specific_power_W_per_kg", "verification")


def _stop(summary: dict, out: Path, start: float, reason: str, code: int) -> int:
    """Write ``demo.json`` saying why the chain stopped (no set-points), print it, return ``code``."""
    summary["stopped"] = reason
    summary["wall_time_s"] = time.perf_counter() - start
    with FileSet() as files:
        files.write_json(out / "demo.json", summary)
    print(f"robur-opt demo: stopped: {reason}; wrote {out}/demo.json", file=sys.stderr)
    return code
