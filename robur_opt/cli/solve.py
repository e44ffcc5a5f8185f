"""``robur-opt solve`` and ``robur-opt sweep``: periodic minimum-power wingbeats by direct collocation."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from robur_opt.cli.checks import finite_number, in_range, speed_list
from robur_opt.cli.simulate import add_config_arguments, load_config_from_args
from robur_opt.ocp.objectives import OBJECTIVES
from robur_opt.runtime import COMPILE_POLICIES, start_figure_renderer
from robur_opt.config_schema import OCP_SPEED_RANGE_M_S
from robur_opt.errors import UserInputError
from robur_opt.io import FileSet, output_folder, speed_label
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.wingbeat import GENE_NAMES
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_report import what_widens
from robur_opt.ocp.mechanism_run import default_coarse_grid, solve_mechanism_wingbeat
from robur_opt.ocp.mechanism_settings import DEFAULT_LINKAGE_BOUNDS, MechanismSettings
from robur_opt.ocp.periodic_flight import FlightOCPSettings, Seed
from robur_opt.ocp.run import seed_record, solve_wingbeat, warm_start_from
from robur_opt.ocp.seed import default_seed, seed_from_archive
from robur_opt.ocp.answer_status import holds_verified_solution, is_verified
from robur_opt.ocp.solution import FAILED_ATTEMPT_FOLDER, write_solution
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.ocp.sweep import SweepPoint, SweepProblem, speed_sweep


def add_ocp_arguments(parser: argparse.ArgumentParser) -> None:
    """Transcription, seed and solver options shared by solve and sweep."""
    add_config_arguments(parser)
    parser.add_argument("--seed-from", type=Path, default=None, help="a robur-opt evolve output folder")
    parser.add_argument("--pick", default="min-power", help="min-power | knee | row index (default min-power)")
    parser.add_argument("--wind-tunnel", action="store_true", help="body held at the speed; mean lift = weight etc.")
    parser.add_argument("--pitch", type=finite_number, default=None, help="wind-tunnel pitch [deg] (default: free trim)")
    parser.add_argument("--no-folding", action="store_true", help="pin the wrist sweep at zero")
    parser.add_argument("--free-morphology", action="store_true", help="optimise wing area and aspect ratio too")
    parser.add_argument("--sinusoidal", action="store_true",
                        help="restrict the joints to the GA's sinusoid family (free genes): the best sinusoid")
    parser.add_argument("--objective", choices=tuple(OBJECTIVES), default="mean_power",
                        help="what to minimise: mean_power (default; the motors' electrical power with --mechanism), "
                             "mean_mechanical_power, peak_motor_current (--mechanism)")
    parser.add_argument("--N", type=int, default=25, help="collocation intervals (default 25)")
    parser.add_argument("--degree", type=int, default=3, help="collocation degree 1-5 (default 3)")
    parser.add_argument("--scheme", choices=("radau", "legendre"), default="radau")
    parser.add_argument("--linear-solver", default="mumps", help="mumps, or an HSL solver (ma27, ma57, ...) if present")
    parser.add_argument("--max-iter", type=int, default=1500, help="IPOPT iteration limit")
    parser.add_argument("--tol", type=finite_number, default=1e-6, help="IPOPT tolerance")
    parser.add_argument("--verbose", action="store_true", help="print IPOPT's iterations")
    parser.add_argument("--compile", choices=COMPILE_POLICIES, default="auto",
                        help="interval functions as compiled C: never | cached (if in the cache) | auto (default: "
                             "background for free joints, sinusoids and the wind tunnel; solve --mechanism compiles "
                             "its problem on first use and waits; the times are in docs/runtime.md) | "
                             "background (on a miss, this run uses the virtual machine, then compiles for the next "
                             "runs in a detached process) | always (compile on a miss and wait)")


def make_settings(args: argparse.Namespace, speed: float, folding: bool) -> tuple[FlightOCPSettings, Collocation, IpoptSettings]:
    """Problem settings, transcription and solver options from the arguments (ranges checked)."""
    if args.pitch is not None and not -45 <= args.pitch <= 45:
        raise UserInputError(f"--pitch={args.pitch} deg must lie in [-45, 45]")
    if args.max_iter < 1 or not 0 < args.tol < 1:
        raise UserInputError("--max-iter must be >= 1 and --tol in (0, 1)")
    settings = FlightOCPSettings(speed_m_s=float(speed), wind_tunnel=args.wind_tunnel, folding=folding,
                                 free_morphology=args.free_morphology, sinusoidal_joints=args.sinusoidal,
                                 pitch_rad=None if args.pitch is None else math.radians(args.pitch),
                                 objective=args.objective)
    return (settings, Collocation(args.N, args.degree, args.scheme),
            IpoptSettings(linear_solver=args.linear_solver, tol=args.tol, max_iter=args.max_iter,
                          print_level=5 if args.verbose else 0, compile=args.compile))


def make_seed(args: argparse.Namespace, model: FlightModel, speed: float, folding: bool) -> Seed:
    seed = seed_from_archive(model, args.seed_from, args.pick, speed) if args.seed_from else default_seed(model, speed)
    if not args.seed_from and not math.isfinite(seed.specific_power_W_per_kg):
        print(f"robur-opt: warning: the default sinusoid's ten-second flight diverges at {speed:g} m/s; the OCP starts "
              "from it anyway and may end in a poor local optimum: seed it from a GA run at this speed "
              "(--seed-from EVOLVE_DIR)", file=sys.stderr)
    if not folding:
        genes = seed.genes.copy()
        genes[GENE_NAMES.index("wrist_sweep_amplitude_rad")] = 0.0
        seed = Seed(genes, seed.pitch_rad, seed.source + ", sweep pinned", seed.specific_power_W_per_kg)
    return seed


def register(subcommands: argparse._SubParsersAction) -> None:
    """Add ``solve`` and ``sweep``."""
    solve = subcommands.add_parser("solve", help="periodic minimum-power wingbeat (direct collocation, IPOPT)")
    solve.add_argument("--speed", type=finite_number, required=True, help="target speed [m/s]")
    solve.add_argument("--warm-start", type=Path, default=None, help="a previous solve folder (primal + dual values)")
    solve.add_argument("--out", type=Path, required=True, help="output folder")
    solve.add_argument("--mechanism", action="store_true",
                       help="mechanism in the loop: dihedral and shoulder incidence made by the linkage from the "
                            "crank inputs, motor limits as constraints, electrical power as objective (solves the "
                            "free-joint optimum first, into OUT/free_joints, and reports the mechanism's cost)")
    solve.add_argument("--front-crank", choices=("revolving", "oscillating", "auto"), default="auto",
                       help="front crank mode with --mechanism (auto: both, keep the better; default)")
    solve.add_argument("--rear-crank", choices=("revolving", "oscillating", "auto"), default="auto",
                       help="rear crank mode with --mechanism (auto: both, keep the better; default)")
    solve.add_argument("--free-linkage", action="store_true",
                       help="with --mechanism: each mechanism's lengths a, b, L are design variables too, within "
                            "mechanism_settings.DEFAULT_LINKAGE_BOUNDS (lever 15-30 mm, crank 10-30 mm, rod 20-80 "
                            "mm), the rod condition L > sqrt(2) b and the closure held; the chosen lengths are in "
                            "solution.json's drive and the export uses them")
    solve.add_argument("--motor", type=Path, default=None, help="motor TOML (default: the embedded motor.toml)")
    solve.add_argument("--coarse-intervals", type=int, default=None, metavar="K",
                       help="with --mechanism: compare the crank-mode combinations on K intervals first and solve "
                            "the best at N from its answer (default N // 2 from N = 16 up: docs/ocp.md; 0: every "
                            "combination at N)")
    add_ocp_arguments(solve)
    solve.set_defaults(run=run_solve)
    sweep = subcommands.add_parser("sweep", help="continuation over speed, with and without folding, GA beside OCP")
    sweep.add_argument("--speeds", type=finite_number, nargs="+", default=[6, 8, 10, 12, 16, 20], help="speeds [m/s]")
    sweep.add_argument("--folding", choices=("both", "on", "off"), default="both")
    sweep.add_argument("--out", type=Path, required=True, help="output folder")
    add_ocp_arguments(sweep)
    sweep.set_defaults(run=run_sweep)


def run_solve(args: argparse.Namespace) -> int:
    """Solve and write; exit 5 when IPOPT did not converge, 6 when the solution failed verification."""
    in_range(args.speed, *OCP_SPEED_RANGE_M_S, "--speed", "m/s")
    folding = not args.no_folding
    settings, transcription, ipopt = make_settings(args, args.speed, folding)
    if args.mechanism and (args.wind_tunnel or args.sinusoidal or args.warm_start is not None):
        raise UserInputError("--mechanism is a free-flight problem: it excludes --wind-tunnel, --sinusoidal and "
                             "--warm-start")
    if args.free_linkage and not args.mechanism:
        raise UserInputError("--free-linkage designs the mechanisms' lengths: it needs --mechanism")
    if args.coarse_intervals is not None and not args.mechanism:
        raise UserInputError(f"--coarse-intervals {args.coarse_intervals}: the crank-mode combinations are compared "
                             "only with --mechanism")
    coarse = default_coarse_grid(transcription, args.coarse_intervals, "--coarse-intervals") if args.mechanism else None
    if args.motor is not None and not args.mechanism:
        raise UserInputError(f"--motor {args.motor}: the motors are in the problem only with --mechanism (export "
                             "--motor checks a free-joint answer against a motor)")
    motor = BrushlessMotor.from_config(args.motor) if args.mechanism else None
    warm = warm_start_from(args.warm_start) if args.warm_start else None
    config = load_config_from_args(args)
    output_folder(args.out)
    start_figure_renderer()   # the input is good: matplotlib imported on the other core while this one solves
    model = FlightModel(config)
    seed = make_seed(args, model, args.speed, folding)
    if args.mechanism:
        if ipopt.compile == "auto":   # the shorter first solve (docs/runtime.md): on a cache miss the library of
            # lane programs (seconds of gcc), the straight-line library built after the command
            ipopt = dataclasses.replace(ipopt, compile="background")
        modes = {"auto": ("revolving", "oscillating"), "revolving": ("revolving",), "oscillating": ("oscillating",)}
        source = str(args.motor) if args.motor else "embedded motor.toml"
        mechanism = MechanismSettings(motor=motor, motor_source=source,
                                      linkage_bounds=DEFAULT_LINKAGE_BOUNDS if args.free_linkage else None)
        solution, record = solve_mechanism_wingbeat(model, settings, transcription, seed, mechanism, ipopt, args.out,
                                                    modes[args.front_crank], modes[args.rear_crank],
                                                    progress=lambda line: print(f"robur-opt: {line}", file=sys.stderr,
                                                                                flush=True), coarse=coarse)
        cost = record["mechanism_cost"]
        drive = record["drive"]
        print(f"mechanism in the loop: {record['specific_power_W_per_kg']:.3f} W/kg electrical against "
              f"{cost['free_joint_mechanical_specific_power_W_per_kg']:.3f} W/kg mechanical with free joints "
              f"(x{cost['electrical_over_free_joint_mechanical']:.2f}); "
              + "; ".join(f"{name} crank {d['crank_mode']}, gear ratio {d['gear_ratio']:.2f}"
                          + (f", a/b/L {1000 * d['a_m']:.1f}/{1000 * d['b_m']:.1f}/{1000 * d['L_m']:.1f} mm"
                             if args.free_linkage else "") for name, d in drive.items())
              + f"; binding: {', '.join(record['binding_limits']) or 'none'}; motor limits met on re-simulation: "
              f"{record['verification'].get('motor_limits_met')}")
        for limit in record["binding_limits"]:   # what holds the answer, and what would widen it
            print(f"binding: {what_widens(limit)}")
    else:
        solution, record = solve_wingbeat(model, settings, transcription, seed, ipopt, warm, args.out, stability=True)
    print(f"{record['status']}: {record['iterations']} iterations, build {record['build_time_s']:.1f} s, "
          f"solve {record['solve_time_s']:.1f} s; {record['specific_power_W_per_kg']:.3f} W/kg at "
          f"{record['frequency_Hz']:.2f} Hz (seed {record['seed']['specific_power_W_per_kg']:.3f} W/kg); "
          f"verification {'passed' if record['verification']['passed'] else 'FAILED'}")
    if record["violated_groups"]:
        print("violated constraint groups: " + ", ".join(record["violated_groups"]))
    if record.get("stability", {}).get("computed"):
        stability = record["stability"]
        print(f"open-loop stability: {'stable' if stability['stable'] else 'UNSTABLE'}, largest Floquet multiplier "
              f"{stability['spectral_radius']:.4f} a beat besides the cyclic x and z (solution.json: stability)")
        closed = stability.get("closed_loop", {})
        if closed.get("computed"):
            print(f"with the beat-to-beat feedback (LQR gains): {'stable' if closed['stable'] else 'UNSTABLE'}, "
                  f"largest multiplier {closed['spectral_radius']:.4f} a beat besides the cyclic x "
                  "(solution.json: stability.closed_loop)")
        elif closed:
            print(f"with the beat-to-beat feedback: not computed ({closed.get('reason')})")
    if "sensitivity" in record:
        top = record["sensitivity"]["parameters"][:3]
        print("the power hinges most on " + ", ".join(f"{row['name']} ({row['elasticity']:+.2f} % per %)" for row in top)
              + " (solution.json: sensitivity)")
    target = args.out
    if not is_verified(record) and holds_verified_solution(args.out):
        target = args.out / FAILED_ATTEMPT_FOLDER
        print(f"the verified solution already in {args.out} is kept; this failed attempt went to {target}",
              file=sys.stderr)
    print(f"wrote {target}/solution.json, trajectory.npz, ocp_solution.npz, wingbeat.png")
    if not record["converged"]:
        return 5
    return 0 if record["verification"]["passed"] else 6


SWEEP_COLUMNS = ["speed_m_s", "folding", "source", "specific_power_W_per_kg", "frequency_Hz", "wing_area_m2",
                 "aspect_ratio", "converged", "verified", "start"]


def run_sweep(args: argparse.Namespace) -> int:
    """Each speed from its seed and by continuation from the previous speed (:func:`speed_sweep`); the seed
    is re-picked at each speed when a GA folder is given for it: a folder per speed named ``v<speed>``
    inside --seed-from, or the one folder for all."""
    speed_list(args.speeds, *OCP_SPEED_RANGE_M_S)
    for speed in args.speeds:
        make_settings(args, speed, True)   # every setting checked before the first solve
    config = load_config_from_args(args)
    output_folder(args.out)
    model = FlightModel(config)
    foldings = {"both": [True, False], "on": [True], "off": [False]}[args.folding]
    rows = []
    for folding in foldings:
        def problem_at(speed: float, folding: bool = folding) -> SweepProblem:
            settings, transcription, ipopt = make_settings(args, speed, folding)
            seed_args = argparse.Namespace(**vars(args))
            if args.seed_from and (args.seed_from / f"v{speed_label(speed)}").exists():
                seed_args.seed_from = args.seed_from / f"v{speed_label(speed)}"
            return SweepProblem(settings, transcription, make_seed(seed_args, model, speed, folding), ipopt)

        def write_point(point: SweepPoint, folding: bool = folding) -> None:
            speed, seed, record = point.speed_m_s, point.problem.seed, point.record
            out = args.out / f"v{speed_label(speed)}_{'folding' if folding else 'nofolding'}"
            write_solution(out, point.solution, record, seed_record(model, seed, speed)[1])
            rows.append([speed, folding, "ga", seed.specific_power_W_per_kg, float(seed.genes[2]),
                         float(seed.genes[0]), float(seed.genes[1]), True, False, "seed"])
            rows.append([speed, folding, "ocp", record["specific_power_W_per_kg"], record["frequency_Hz"],
                         record["morphology"]["wing_area_m2"], record["morphology"]["aspect_ratio"],
                         record["converged"], record["verification"]["passed"], point.start])
            seed_power = (f"{seed.specific_power_W_per_kg:.2f} W/kg" if math.isfinite(seed.specific_power_W_per_kg)
                          else "its ten-second flight diverged")
            print(f"v = {speed:g} m/s, folding {folding}: seed ({seed.source}) {seed_power}, "
                  f"OCP {record['specific_power_W_per_kg']:.2f} W/kg ({record['status']}, from the "
                  f"{point.start}, {record['iterations']} iterations, {record['solve_time_s']:.1f} s, "
                  f"verification {'passed' if record['verification']['passed'] else 'FAILED'})")

        speed_sweep(model, args.speeds, problem_at, write_point)
    with FileSet() as files:   # table, JSON and figure together
        files.write_csv(args.out / "sweep.csv", SWEEP_COLUMNS, rows)
        files.write_json(args.out / "sweep.json",
                         {"columns": SWEEP_COLUMNS, "rows": [dict(zip(SWEEP_COLUMNS, r)) for r in rows]})
        _plot_sweep(files, args.out, rows)
    return 0 if all(r[7] for r in rows) else 5


def _plot_sweep(files: FileSet, folder: Path, rows: list[list]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 5))
    for folding in (True, False):
        for source, style in (("ga", "s--"), ("ocp", "o-")):
            pts = sorted((r[0], r[3]) for r in rows if r[1] is folding and r[2] == source and np.isfinite(r[3]))
            if pts:
                axis.plot(*zip(*pts), style, label=f"{source.upper()}, {'folding' if folding else 'no folding'}")
    axis.set_xlabel("speed [m/s]")
    axis.set_ylabel("specific mechanical power [W/kg]")
    axis.grid(True, alpha=0.3)
    axis.legend()
    try:
        files.save_figure(folder / "sweep_power.png", figure, dpi=110, bbox_inches="tight")
    finally:
        plt.close(figure)
