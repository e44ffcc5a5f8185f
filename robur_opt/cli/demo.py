"""``robur-opt demo``: GA -> OCP -> motor angles on the embedded defaults, in well under two minutes.

1. a small epsilon-MOGA run over the sinusoidal wingbeat at the demo speed (ten-second flights);
2. the periodic minimum-power OCP seeded from its lowest-power member within 1 m of level flight,
   verified by re-simulation;
3. the optimum's dihedral and shoulder incidence turned into the crank inputs and motor angles of the front
   and rear mechanisms (revolving crank where the stroke allows it, else oscillating);
4. one figure and the files: ``demo.json``, ``archive.csv`` (GA), ``solution.json``/``trajectory.npz`` (OCP),
   ``motor_angles.csv`` and ``demo.png``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from robur_opt.cli.checks import finite_number
from robur_opt.errors import UserInputError
from robur_opt.ga.executor import InProcessExecutor
from robur_opt.ga.genome import flight_genome_bounds
from robur_opt.ga.objectives import OBJECTIVE_NAMES, FlightProblemSpec
from robur_opt.ga.outputs import write_run_outputs
from robur_opt.ga.run import RunSettings, evolve
from robur_opt.io import FileSet, RunFolderLock, output_folder
from robur_opt.models.dynamics import default_flight_model
from robur_opt.models.linkage import LinkageConfigurationError
from robur_opt.models.linkage_trajectory import crank_trajectory
from robur_opt.models.wing_drive import WingDrive
from robur_opt.models.wingbeat import GENE_NAMES
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.seed import seed_from_archive


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = subcommands.add_parser("demo", help="GA -> OCP -> motor angles on the embedded defaults")
    parser.add_argument("--out", type=Path, default=Path("robur_demo"), help="output folder (default robur_demo)")
    parser.add_argument("--speed", type=finite_number, default=10.0, help="flight speed [m/s] (default 10)")
    parser.add_argument("--population", type=int, default=16, help="GA population (default 16)")
    parser.add_argument("--generations", type=int, default=6, help="GA generations (default 6)")
    parser.add_argument("--N", type=int, default=20, help="OCP collocation intervals (default 20)")
    parser.set_defaults(run=run)


def motor_angles(drive: WingDrive, t: np.ndarray, q: np.ndarray, period: float) -> tuple[dict[str, np.ndarray], dict]:
    """Motor angles of both mechanisms for a dihedral/shoulder-incidence trajectory over one period."""
    theta_front, theta_rear = drive.mechanism_angles(q[:, 0], q[:, 1])
    columns, modes = {"t_s": t}, {}
    for name, link, theta, labels in (("front", drive.front, theta_front, ("u1_rad", "u2_rad")),
                                      ("rear", drive.rear, theta_rear, ("u3_rad", "u4_rad"))):
        try:
            crank = crank_trajectory(link, t, theta, period, mode="revolving")
        except LinkageConfigurationError:
            crank = crank_trajectory(link, t, theta, period, mode="oscillating")
        columns[labels[0]], columns[labels[1]] = crank.u1, crank.u2
        modes[name] = crank.mode
    return columns, modes


def run(args: argparse.Namespace) -> int:
    """Run the demo; exit 5 if the OCP failed, 6 if its answer did not verify."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not 4 <= args.population <= 200 or args.population % 2:
        raise UserInputError(f"--population={args.population} must be even and in [4, 200]")
    if not 0 <= args.generations <= 100 or not 4 <= args.N <= 200 or not 3 <= args.speed <= 25:
        raise UserInputError("--generations in [0, 100], --N in [4, 200] and --speed in [3, 25] m/s")
    out = output_folder(args.out)
    with RunFolderLock(out):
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
    seed = seed_from_archive(model, ga_folder, "min-power", args.speed)
    solution, record = solve_wingbeat(model, FlightOCPSettings(args.speed), Collocation(args.N, 3, "radau"), seed,
                                      out=out / "ocp")
    drive = WingDrive.from_config()
    tr = solution.dense
    columns, modes = motor_angles(drive, tr["t"][:-1], tr["q"][:-1], solution.period_s)
    names = list(columns)
    summary = {
        "speed_m_s": args.speed, "ga": {"evaluations": result.evaluations, "archive_size": len(result.archive_F),
                                        "seed": record["seed"], "wall_time_s": ga_time},
        "ocp": {k: record[k] for k in ("status", "converged", "iterations", "build_time_s", "solve_time_s",
                                       "frequency_Hz", "specific_power_W_per_kg", "verification")},
        "mechanism": {"front": drive.front.as_dict(), "rear": drive.rear.as_dict(), "bevel_ratio": drive.bevel_ratio,
                      "crank_modes": modes},
        "wall_time_s": time.perf_counter() - start,
    }
    figure, axes = plt.subplots(2, 2, figsize=(12, 8))
    axes[0, 0].scatter(result.records["rec_F"][:, 0], result.records["rec_F"][:, 1], s=5, c="0.7", label="evaluated")
    axes[0, 0].plot(result.archive_F[:, 0], result.archive_F[:, 1], "o-", color="C3", label="GA archive")
    axes[0, 0].axhline(record["specific_power_W_per_kg"], color="C0", label="OCP optimum (level, periodic)")
    axes[0, 0].set_xlabel("horizontality [m]")
    axes[0, 0].set_ylabel("specific power [W/kg]")
    axes[0, 0].set_xlim(0, max(5.0, float(np.max(result.archive_F[:, 0])) * 1.1))
    axes[0, 0].set_ylim(0, float(np.max(result.archive_F[:, 1])) * 1.2)
    axes[0, 0].legend(fontsize=8)
    phase = tr["t"] / solution.period_s
    for k, name in enumerate(("dihedral", "shoulder incidence", "wrist sweep", "wrist incidence")):
        axes[0, 1].plot(phase, np.degrees(tr["q"][:, k]), label=name)
    axes[0, 1].set_xlabel("phase t / T")
    axes[0, 1].set_ylabel("joint angle [deg]")
    axes[0, 1].legend(fontsize=8)
    axes[1, 0].plot(phase, tr["power_abs_W"], label="sum |tau qdot|, both wings")
    axes[1, 0].set_xlabel("phase t / T")
    axes[1, 0].set_ylabel("power [W]")
    axes[1, 0].legend(fontsize=8)
    for name in names[1:]:
        axes[1, 1].plot(columns["t_s"] / solution.period_s, np.degrees(np.unwrap(columns[name])), label=name)
    axes[1, 1].set_xlabel("phase t / T")
    axes[1, 1].set_ylabel("motor angle [deg]")
    axes[1, 1].legend(fontsize=8)
    for axis in axes.ravel():
        axis.grid(True, alpha=0.3)
    figure.suptitle(f"robur-opt demo at {args.speed:g} m/s: GA seed {seed.specific_power_W_per_kg:.1f} W/kg -> OCP "
                    f"{record['specific_power_W_per_kg']:.1f} W/kg at {record['frequency_Hz']:.2f} Hz "
                    f"({'verified' if record['verification']['passed'] else 'NOT verified'})")
    figure.tight_layout()
    try:
        with FileSet() as files:
            files.write_csv(out / "motor_angles.csv", names, zip(*[columns[n] for n in names]))
            files.save_figure(out / "demo.png", figure, dpi=100)
            files.write_json(out / "demo.json", summary)
    finally:
        plt.close(figure)
    print(f"GA: {result.evaluations} flights in {ga_time:.0f} s, seed {seed.specific_power_W_per_kg:.2f} W/kg; "
          f"OCP: {record['status']}, {record['specific_power_W_per_kg']:.2f} W/kg at {record['frequency_Hz']:.2f} Hz, "
          f"verification {'passed' if record['verification']['passed'] else 'FAILED'}; "
          f"crank modes {modes}; {summary['wall_time_s']:.0f} s in all")
    print(f"wrote {out}/demo.json, demo.png, motor_angles.csv, ga/, ocp/")
    if not record["converged"]:
        return 5
    return 0 if record["verification"]["passed"] else 6
