"""``robur-opt demo``: the whole chain on the embedded defaults, each stage's answer and time on a line of
its own, in about 40 s from an empty cache.

1. ``ga/``: a small epsilon-MOGA run over the sinusoidal wingbeat at the demo speed (ten-second flights
   from level: its power is an open-loop flight's, neither periodic nor trimmed);
2. ``sinusoid/``: its lowest-power member within 1 m of level flight polished by the best-sinusoid NLP, the
   wing's area and aspect ratio free: a periodic, level, verified sinusoid;
3. ``ocp/``: the periodic minimum-power OCP from it, joints and wing free (no longer sinusoidal);
4. ``mechanism/``: the mechanism-in-the-loop OCP from that optimum and its wing: the linkage makes dihedral
   and shoulder incidence, the motors' limits are constraints, the gear ratios are chosen, the electrical
   power is the objective (both cranks oscillating, the combination that verifies at coarse grids; ``solve
   --mechanism`` tries the others);
5. ``motor_angles.csv`` (+ ``motor_angles.json``): the export of that answer (``robur-opt export
   DEMO/mechanism`` writes the same), written only when the motors can make it; ``demo.json`` with every
   stage and its bounds, and ``demo.png``, one panel per stage.

An answer on a bound gets a sentence saying which bound and what widens it
(:mod:`robur_opt.ocp.answer_bounds`, :func:`robur_opt.ocp.mechanism_report.what_widens`).  ``--compile
auto`` compiles every problem's library once, in the background after its solve (the mechanism's too: about
2.5 minutes of gcc at the lowest priority, after which a second demo takes about 15 s).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from robur_opt.cli.checks import finite_number
from robur_opt.cli.demo_figure import demo_figure
from robur_opt.cli.simulate import add_config_arguments, load_config_from_args, parse_assignments
from robur_opt.errors import EXIT_NOT_VERIFIED, EXIT_REFUSED, EXIT_SOLVE_FAILED, UserInputError
from robur_opt.ga.executor import InProcessExecutor
from robur_opt.ga.genome import flight_genome_bounds
from robur_opt.ga.objectives import OBJECTIVE_NAMES, FlightProblemSpec
from robur_opt.ga.outputs import write_run_outputs
from robur_opt.ga.run import RunSettings, evolve
from robur_opt.io import FileSet, RunFolderLock, output_folder, write_json
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.wingbeat import GENE_NAMES, gene_bounds
from robur_opt.ocp.answer_bounds import answer_bounds
from robur_opt.ocp.answer_status import is_verified, status_problem
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.flight_settings import Seed
from robur_opt.ocp.mechanism_report import what_widens
from robur_opt.ocp.mechanism_run import seed_from_solution, solve_mechanism_wingbeat
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.solution import OCPSolution
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.pipeline import GARun
from robur_opt.runtime import COMPILE_POLICIES, builds_held
from robur_opt.setpoints import SetpointsRefused, check_setpoint_arguments, motor_setpoints

def register(subcommands: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = subcommands.add_parser("demo", help="GA -> polished sinusoid -> OCP -> mechanism in the loop -> motor "
                                                 "set-points on the embedded defaults")
    parser.add_argument("--out", type=Path, default=Path("robur_demo"), help="output folder (default robur_demo)")
    parser.add_argument("--speed", type=finite_number, default=10.0, help="flight speed [m/s] (default 10)")
    parser.add_argument("--population", type=int, default=16, help="GA population (default 16)")
    parser.add_argument("--generations", type=int, default=6, help="GA generations (default 6)")
    parser.add_argument("--N", type=int, default=20,
                        help="collocation intervals of the sinusoid and the free-joint OCP (default 20)")
    parser.add_argument("--mechanism-N", type=int, default=12,
                        help="mechanism-in-the-loop OCP collocation intervals (default 12)")
    parser.add_argument("--rate", type=finite_number, default=1000.0, help="set-point rate [Hz] (default 1000)")
    parser.add_argument("--compile", choices=COMPILE_POLICIES, default="auto",
                        help="how the OCPs' interval functions run (default auto: CasADi's virtual machine on a "
                             "cache miss, each library, the mechanism's too, compiled in the background after "
                             "its solve for the next runs; never: no compiler)")
    add_config_arguments(parser)
    parser.add_argument("--overwrite", action="store_true",
                        help="run in a folder that holds files an earlier demo did not make, replacing the demo's "
                             "own files there (ga/, sinusoid/, ocp/, mechanism/, demo.*, motor_angles.*)")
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
    with RunFolderLock(out), builds_held():   # the libraries' builders start once the demo has ended
        claim_folder(out, args.overwrite)
        return _run_demo(args, out, plt)


class StageLines:
    """Prints each stage's answer as it ends, numbered, with the seconds it took."""

    def __init__(self, stages: int) -> None:
        self.stages, self.done, self.clock = stages, 0, time.perf_counter()

    def __call__(self, name: str, text: str, bounds: list[str] = ()) -> float:
        """Print stage ``name``'s line (and a ``  on a bound:`` line each) and return its time [s]."""
        now = time.perf_counter()
        seconds, self.clock, self.done = now - self.clock, now, self.done + 1
        print(f"{self.done}/{self.stages} {name}: {text} [{seconds:.1f} s]", flush=True)
        for sentence in bounds:
            print(f"    on a bound: {sentence}", flush=True)
        return seconds


def _answer_line(record: dict) -> str:
    """An OCP answer's power, frequency and wing, and whether it verified."""
    area, aspect_ratio = record["morphology"]["wing_area_m2"], record["morphology"]["aspect_ratio"]
    verdict = "verified" if is_verified(record) else f"NOT verified ({status_problem(record)})"
    return (f"{record['specific_power_W_per_kg']:.2f} W/kg at {record['frequency_Hz']:.2f} Hz, wing "
            f"{area:.3f} m^2, AR {aspect_ratio:.2f}, {record['iterations']} iterations ({verdict})")


def _run_demo(args: argparse.Namespace, out: Path, plt) -> int:
    start = time.perf_counter()
    line = StageLines(5)
    overrides = tuple(sorted(parse_assignments(args.overrides, "--set").items()))
    model = FlightModel(load_config_from_args(args))
    ipopt = IpoptSettings(compile=args.compile)
    # 1. the GA: open-loop ten-second flights, the lowest-power member near level flight picked
    spec = FlightProblemSpec(speed_m_s=args.speed, threads=2, overrides=overrides,
                             config_path=None if args.config is None else str(args.config))
    executor = InProcessExecutor(spec)
    lower, upper = flight_genome_bounds(executor.problem.config)
    result = evolve(executor, lower, upper, RunSettings(population_size=args.population, generations=args.generations,
                                                        seed=0), checkpoint_folder=out / "ga", log=lambda _: None)
    write_run_outputs(result, out / "ga", GENE_NAMES, OBJECTIVE_NAMES,
                      {"seed": 0, "speed_m_s": args.speed, "folding": True, "title": "demo GA"})
    ga_seed = GARun(result, args.speed, True, model).seed("min-power")   # in memory: the files are for the user
    ga_time = line("GA", f"{result.evaluations} ten-second flights; the lowest-power member within 1 m of level "
                         f"flies at {ga_seed.specific_power_W_per_kg:.1f} W/kg (open loop from level: neither periodic "
                         "nor trimmed, so far above a periodic answer)")
    summary: dict = {"speed_m_s": args.speed, "ga": {"evaluations": result.evaluations,
                                                     "archive_size": len(result.archive_F),
                                                     "seed_specific_power_W_per_kg": ga_seed.specific_power_W_per_kg,
                                                     "wall_time_s": ga_time}}
    # 2. the polished sinusoid, the wing free; 3. the free-joint OCP from it, the wing free
    polish_settings = FlightOCPSettings(args.speed, sinusoidal_joints=True, free_morphology=True)
    sinusoid, sinusoid_record = solve_wingbeat(model, polish_settings, Collocation(args.N, 3, "radau"), ga_seed, ipopt,
                                               out=out / "sinusoid")
    summary["ga"]["seed"] = sinusoid_record["seed"]   # the GA member as the polish's record describes it
    if (stopped := _stage_summary(summary, "sinusoid", sinusoid, sinusoid_record, line, "polished sinusoid, wing free",
                                  out, start)) is not None:
        return stopped
    polished = Seed(np.clip(sinusoid.sinusoid_genes, *gene_bounds(model.config)), sinusoid.pitch_rad,
                    "the demo's polished sinusoid", sinusoid.specific_power_W_per_kg, args.speed, True)
    free_settings = FlightOCPSettings(args.speed, free_morphology=True)
    solution, record = solve_wingbeat(model, free_settings, Collocation(args.N, 3, "radau"), polished, ipopt,
                                      out=out / "ocp")
    if (stopped := _stage_summary(summary, "ocp", solution, record, line, "OCP, joints and wing free",
                                  out, start)) is not None:
        return stopped
    # 4. the mechanism in the loop, flying the OCP answer's wing, gear ratios chosen
    drive, drive_record = solve_mechanism_wingbeat(
        model, FlightOCPSettings(args.speed), Collocation(args.mechanism_N, 3, "radau"),
        seed_from_solution(solution, "the demo's free-joint optimum, wing free"), out=out / "mechanism",
        ipopt=IpoptSettings(compile="background" if args.compile == "auto" else args.compile),
        front_modes=("oscillating",), rear_modes=("oscillating",), free_joint=(solution, record))
    ratios = ", ".join(f"{name} {d['crank_mode']} {d['gear_ratio']:.1f}:1" for name, d in drive_record["drive"].items())
    summary["mechanism"] = {k: drive_record[k] for k in RECORD_SUMMARY + ("drive", "binding_limits",
                                                                          "electrical_specific_power_W_per_kg")}
    summary["mechanism"]["electrical_over_free_joint_mechanical"] = \
        drive_record["mechanism_cost"]["electrical_over_free_joint_mechanical"]
    verdict = "verified, within the motor limits" if is_verified(drive_record) else \
        f"NOT verified ({status_problem(drive_record)})"
    summary["mechanism"]["wall_time_s"] = line(
        "mechanism in the loop", f"{drive_record['specific_power_W_per_kg']:.2f} W/kg electrical "
        f"({drive_record['mechanism_cost']['electrical_over_free_joint_mechanical']:.2f}x the OCP's mechanical) at "
        f"{drive_record['frequency_Hz']:.2f} Hz, gear ratios {ratios}, {drive_record['iterations']} iterations "
        f"({verdict})", [what_widens(limit) for limit in drive_record["binding_limits"]])
    if not is_verified(drive_record):
        return _stop(summary, out, start, f"the mechanism-in-the-loop OCP holds {status_problem(drive_record)}",
                     EXIT_SOLVE_FAILED if not drive_record["converged"] else EXIT_NOT_VERIFIED)
    # 5. the set-points, checked against the motors and the linkage
    try:
        setpoints = motor_setpoints(drive_record, drive.dense, args.rate, source=str(out / "mechanism"))
    except SetpointsRefused as refusal:
        summary["motor_setpoints"] = {"written": False, "refused": refusal.reason,
                                      "feasibility": refusal.report}
        return _stop(summary, out, start, f"motor set-points refused: {refusal.reason}", EXIT_REFUSED)
    binding = setpoints.sidecar["feasibility"]["binding_limits"]
    summary["motor_setpoints"] = {"written": True, "file": "motor_angles.csv", "rate_Hz": setpoints.sidecar["rate_Hz"],
                                  "feasible": setpoints.feasible, "binding_limits": binding,
                                  "source": setpoints.sidecar["source"]}
    figure = demo_figure(plt, args.speed, result, ga_seed, (sinusoid, sinusoid_record), (solution, record),
                         (drive, drive_record), setpoints.columns)
    try:
        with FileSet() as files:
            setpoints.stage(files, out / "motor_angles.csv")
            files.save_figure(out / "demo.png", figure, dpi=100)
            summary["wall_time_s"] = time.perf_counter() - start
            files.write_json(out / "demo.json", summary)
    finally:
        plt.close(figure)
    line("set-points", f"motor_angles.csv at {args.rate:g} Hz, checked feasible against the motors and the linkage "
                       f"(binding: {', '.join(binding) or 'none'})")
    print(f"{summary['wall_time_s']:.0f} s in all; wrote {out}/demo.json, demo.png, motor_angles.csv (+ .json), ga/, "
          "sinusoid/, ocp/, mechanism/")
    return 0


def _stage_summary(summary: dict, key: str, solution: OCPSolution, record: dict, line: StageLines, name: str,
                   out: Path, start: float) -> int | None:
    """Put an OCP stage's record into ``summary`` and print its line (with the bounds it sits on); the demo's
    exit code when it is no answer to go on from, else None."""
    bounds = answer_bounds(solution) if is_verified(record) else []
    summary[key] = {**{k: record[k] for k in RECORD_SUMMARY}, "morphology": record["morphology"],
                    "at_bounds": bounds}
    summary[key]["wall_time_s"] = line(name, _answer_line(record), bounds)
    if is_verified(record):
        return None
    return _stop(summary, out, start, f"the {name} holds {status_problem(record)}",
                 EXIT_SOLVE_FAILED if not record["converged"] else EXIT_NOT_VERIFIED)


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
