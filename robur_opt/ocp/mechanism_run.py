"""Mechanism in the loop from a seed to verified files, and what the mechanism costs.

1. the free-joint optimum at the same speed (the reference, written to ``OUT/free_joints``);
2. the mechanism-in-the-loop problem started from it, for each crank-mode combination asked for (the
   choice is discrete: the optimum is the best converged and verified one);
3. the cost of the mechanism: its electrical power against the free-joint optimum's mechanical power and
   against the electrical power the free-joint optimum would draw through the same drive (no limits).
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
from pathlib import Path
from typing import Any, Callable

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.forked_tasks import forked_workers
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.motor_drive import drive_wingbeat
from robur_opt.models.wingbeat import gene_bounds
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_settings import CRANK_MODES, MechanismSettings
from robur_opt.ocp.modes.mechanism import MechanismDrive
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP, Seed
from robur_opt.ocp.run import NOT_YET_VERIFIED, seed_record, solve_wingbeat, verify_record
from robur_opt.ocp.side_by_side import solve_side_by_side
from robur_opt.ocp.solution import OCPSolution, is_verified, prefetch_wingbeat_png, write_solution
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.setpoints import resample_periodic

LOG = logging.getLogger(__name__)


def seed_from_solution(solution: OCPSolution) -> Seed:
    """A seed carrying a solution's frequency, morphology and mean pitch (the genes set the scales)."""
    genes = solution.mode.seed.genes.copy()
    genes[:2] = solution.morphology
    genes[2] = solution.frequency_hz
    # a free wing may end a hair outside the genome's bounds (IPOPT's bound relaxation)
    genes = np.clip(genes, *gene_bounds(solution.mode.config))
    return Seed(genes, float(np.mean(solution.dense["pitch"])), "free-joint optimum",
                solution.specific_power_W_per_kg)


def free_joint_electrical(solution: OCPSolution, mechanism: MechanismSettings,
                          gear_ratios: dict[str, float] | None = None, samples: int = 400) -> dict[str, Any]:
    """The free-joint optimum driven through the mechanism and motors (closed-form crank inputs, exact motor
    model, limits not enforced) behind ``gear_ratios`` (front, rear; the motor's own when None): mean
    electrical power and the feasibility report's verdict."""
    period = solution.period_s
    t = np.arange(samples) * period / samples
    s = t / period
    tau = resample_periodic(solution.dense["t"], solution.dense["tau"], t)
    q = solution.coordinates(s)[0][:, 3:]
    motors = drive_wingbeat(mechanism.drive, mechanism.motor, t, q, tau, period, gear_ratios=gear_ratios)
    no_regeneration = sum(m["mean_electrical_power_no_regeneration_W"] for m in motors.report["motors"].values())
    return {"mean_electrical_power_no_regeneration_W": float(no_regeneration), "feasible": motors.report["feasible"],
            "max_current_A": float(max(m["current"]["worst"] for m in motors.report["motors"].values())),
            "crank_modes": {k: v["crank_mode"] for k, v in motors.report["mechanisms"].items()},
            "gear_ratios": {k: v["gear_ratio"] for k, v in motors.report["mechanisms"].items()}}


def solve_mechanism_wingbeat(
    model: FlightModel, settings: FlightOCPSettings, transcription: Collocation, seed: Seed,
    mechanism: MechanismSettings | None = None, ipopt: IpoptSettings | None = None, out: Path | None = None,
    front_modes: tuple[str, ...] = ("revolving",), rear_modes: tuple[str, ...] = ("revolving",),
    free_joint: tuple[OCPSolution, dict[str, Any]] | None = None, progress: Callable[[str], None] | None = None,
) -> tuple[OCPSolution, dict[str, Any]]:
    """The mechanism-in-the-loop optimum over the crank-mode combinations asked for, with the cost report.

    ``free_joint``: the free-joint optimum at the same speed and settings (solution, record), when the caller
    has it already (it is then neither solved again nor written to ``OUT/free_joints``).  ``progress``: called
    with one line after the free-joint solve and after each combination (a solve at N = 25 takes minutes)."""
    progress = progress or (lambda line: None)
    mechanism = mechanism or MechanismSettings()
    for mode in (*front_modes, *rear_modes):
        if mode not in CRANK_MODES:
            raise UserInputError(f"crank mode {mode!r} must be one of {', '.join(CRANK_MODES)}")
    if free_joint is None:
        # re-simulated once a core is free (below): the combinations start from it either way
        free, free_record = solve_wingbeat(model, settings, transcription, seed, ipopt, verify_solution=False)
        progress(f"free joints: {_outcome(free_record)}")
    else:
        free, free_record = free_joint
    seed_series = seed_record(model, seed, settings.speed_m_s)[1] if out is not None else None
    if out is not None and free_joint is None:   # written at the end: its figure drawn while the combinations solve
        prefetch_wingbeat_png(free, seed_series)
    if free_record["converged"]:
        reference_seed, reference = seed_from_solution(free), free.coordinates
    else:
        LOG.warning("the free-joint reference did not converge (%s): starting the mechanism from the seed",
                    free_record["status"])
        reference_seed, reference = seed, None
    combinations, ocps = [], []
    for front, rear in itertools.product(front_modes, rear_modes):
        options = dataclasses.replace(mechanism, front_crank=front, rear_crank=rear)
        try:
            mode = MechanismDrive(model, settings, reference_seed, options, reference)
        except ValueError as error:
            LOG.warning("crank modes front %s, rear %s skipped: %s", front, rear, error)
            continue
        combinations.append((front, rear))
        ocps.append(PeriodicFlightOCP.of(mode, transcription))
    if not ocps:
        raise UserInputError("no crank-mode combination could start from the reference wingbeat")
    workers, finished = forked_workers(len(ocps)), []

    def done(index: int, solution: OCPSolution) -> None:
        finished.append(solution)
        front, rear = combinations[index]
        progress(f"crank modes front {front}, rear {rear} ({len(finished)} of {len(ocps)} done): "
                 f"{_outcome(solution.record)}")
        if 0 < len(ocps) - len(finished) < workers:   # a core is free while the last solves run: re-simulate
            verify_record(free)                         # the reference and
            verify_record(_ranked(finished)[0])         # the best so far (kept if none of those beats it)

    solved = solve_side_by_side(ocps, ipopt, done, workers)
    verify_record(free)
    # re-simulated in order of power until one verifies: the kept answer is the best converged and verified one
    ranked = _ranked(solved)
    solution = ranked[0]
    for candidate in ranked:
        if candidate.record["converged"] and is_verified(verify_record(candidate)):
            solution = candidate
            break
    record = solution.record
    mass = solution.total_mass_kg
    # through the gearheads the mechanism answer chose (the comparison isolates what the wingbeat changes)
    chosen = dataclasses.replace(mechanism, drive=solution.mode.chosen_drive(solution.beat))   # its lengths too
    through_drive = free_joint_electrical(free, chosen, {k: v["gear_ratio"] for k, v in record["drive"].items()}) \
        if free_record["converged"] else None
    record["mechanism_cost"] = {
        "free_joint_mechanical_specific_power_W_per_kg": free_record["specific_power_W_per_kg"],
        "free_joint_converged": free_record["converged"],
        "free_joint_through_drive": through_drive,
        "mechanism_electrical_specific_power_W_per_kg": record["specific_power_W_per_kg"],
        "mechanism_wing_mechanical_specific_power_W_per_kg":
            record["mechanism_in_the_loop"]["dense_grid"]["mean_wing_mechanical_power_W"] / mass,
        "electrical_over_free_joint_mechanical":
            record["specific_power_W_per_kg"] / free_record["specific_power_W_per_kg"],
        "combinations": [{"front": r["mechanism_in_the_loop"]["crank_modes"]["front"],
                          "rear": r["mechanism_in_the_loop"]["crank_modes"]["rear"], "status": r["status"],
                          "verified": _verified(r),
                          "why_not_verified": r["verification"].get("failed_checks") if _verified(r) is False
                          else None,
                          "gear_ratios": {k: v["gear_ratio"] for k, v in r["drive"].items()},
                          "specific_power_W_per_kg": r["specific_power_W_per_kg"],
                          "iterations": r["iterations"], "solve_time_s": r["solve_time_s"]}
                         for r in (a.record for a in solved)],
    }
    if out is not None:   # written only now: an interrupt before this point changes no file
        if free_joint is None:
            write_solution(Path(out) / "free_joints", free, free_record, seed_series)
        write_solution(Path(out), solution, record, seed_series)
    return solution, record



def _ranked(solutions: list[OCPSolution]) -> list[OCPSolution]:
    """Converged first, in order of power."""
    return sorted(solutions, key=lambda a: a.record["mean_power_W"] if a.record["converged"] else np.inf)


def _verified(record: dict[str, Any]) -> bool | None:
    """Whether a combination's answer verified: None when it was not re-simulated (it did not converge, or a
    combination of lower power verified first)."""
    if not record["converged"] or record["verification"].get("message") == NOT_YET_VERIFIED:
        return None
    return bool(record["verification"]["passed"])


def _outcome(record: dict[str, Any]) -> str:
    """One solve's outcome for a progress line."""
    verdict = {True: "verified", False: "not verified", None: "not yet verified"}[_verified(record)]
    return (f"{record['status']}, {verdict}, {record['specific_power_W_per_kg']:.3f} W/kg, "
            f"{record['iterations']} iterations, {record['solve_time_s']:.1f} s")
