"""Mechanism in the loop from a seed to verified files, and what the mechanism costs.

1. the free-joint optimum at the same speed (the reference, written to ``OUT/free_joints``);
2. the mechanism-in-the-loop problem for each crank-mode combination asked for (the choice is discrete:
   the optimum is the best converged and verified one), in two rounds side by side: those with an
   oscillating front crank start from the free-joint optimum, those with a revolving one from the best
   answer of the first round (:data:`FIRST_ROUND_FRONT_CRANK`);
   With a ``coarse`` grid, the combinations are compared there first and only the best is solved on the
   asked grid, from its coarse answer (:func:`refined_on`); when it does not verify, every combination is
   solved on the asked grid as without it;
3. when no answer from the free-joint optimum converged and verified, the same rounds again from the
   free-joint optimum on a coarser grid (another local optimum, so another path: :func:`retry_reference_grid`),
   the kept answer the best verified of both;
4. the cost of the mechanism: its electrical power against the free-joint optimum's mechanical power and
   against the electrical power the free-joint optimum would draw through the same drive (no limits).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import logging
from pathlib import Path
from typing import Any, Callable

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.runtime import builds_held, forked_workers
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.motor_drive import drive_wingbeat
from robur_opt.models.wingbeat import gene_bounds
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_settings import CRANK_MODES, MechanismSettings
from robur_opt.ocp.objectives import objective_named
from robur_opt.ocp.modes.mechanism import MechanismDrive, ReferenceMotion
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP, Seed
from robur_opt.ocp.run import NOT_YET_VERIFIED, add_answer_records, seed_record, solve_wingbeat, verify_record
from robur_opt.ocp.side_by_side import solve_side_by_side
from robur_opt.ocp.solution import OCPSolution, is_verified, prefetch_wingbeat_png, write_solution
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.periodic_signal import resample_periodic

LOG = logging.getLogger(__name__)


def seed_from_solution(solution: OCPSolution, source: str = "free-joint optimum") -> Seed:
    """A seed carrying a solution's frequency, morphology and mean pitch (the genes set the scales), and
    ``source``: what the solution is."""
    genes = solution.mode.seed.genes.copy()
    genes[:2] = solution.morphology
    genes[2] = solution.frequency_hz
    # a free wing may end a hair outside the genome's bounds (IPOPT's bound relaxation)
    genes = np.clip(genes, *gene_bounds(solution.mode.config))
    return Seed(genes, float(np.mean(solution.dense["pitch"])), source, solution.specific_power_W_per_kg)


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


@builds_held()   # the libraries' builders start once every combination has solved: none runs beside gcc
def solve_mechanism_wingbeat(
    model: FlightModel, settings: FlightOCPSettings, transcription: Collocation, seed: Seed,
    mechanism: MechanismSettings | None = None, ipopt: IpoptSettings | None = None, out: Path | None = None,
    front_modes: tuple[str, ...] = ("revolving",), rear_modes: tuple[str, ...] = ("revolving",),
    free_joint: tuple[OCPSolution, dict[str, Any]] | None = None, progress: Callable[[str], None] | None = None,
    records: bool = True, coarse: Collocation | None = None,
) -> tuple[OCPSolution, dict[str, Any]]:
    """The mechanism-in-the-loop optimum over the crank-mode combinations asked for, with the cost report.

    ``free_joint``: the free-joint optimum at the same speed and settings (solution, record), when the caller
    has it already (it is then neither solved again nor written to ``OUT/free_joints``).  ``progress``: called
    with one line after the free-joint solve and after each combination (a solve at N = 25 takes minutes).
    ``records``: add the verified answer's stability and sensitivity records (off where only its power is
    wanted: the motor sizing's many solves).  ``coarse``: compare the combinations on this (coarser) grid
    first and solve only the best on ``transcription`` (the module docstring; ``solve --mechanism`` at N = 25
    compares them at N = 12, docs/ocp.md).  The answer is always one solved on ``transcription``."""
    progress = progress or (lambda line: None)
    mechanism = mechanism or MechanismSettings()
    for mode in (*front_modes, *rear_modes):
        if mode not in CRANK_MODES:
            raise UserInputError(f"crank mode {mode!r} must be one of {', '.join(CRANK_MODES)}")
    reference_settings = free_joint_settings(settings)
    if free_joint is None:
        # re-simulated once a core is free (below): the combinations start from it either way
        free, free_record = solve_wingbeat(model, reference_settings, transcription, seed, ipopt, verify_solution=False)
        progress(f"free joints: {_outcome(free_record)}")
    else:
        free, free_record = free_joint
    seed_series = seed_record(model, seed, settings.speed_m_s)[1] if out is not None else None
    if out is not None and free_joint is None:   # written at the end: its figure drawn while the combinations solve
        prefetch_wingbeat_png(free, seed_series)
    if free_record["converged"]:
        free_start = MechanismStart(seed_from_solution(free), free.coordinates, None)
    else:
        LOG.warning("the free-joint reference did not converge (%s): starting the mechanism from the seed",
                    free_record["status"])
        free_start = MechanismStart(seed, None, None)
    rounds = crank_mode_rounds(front_modes, rear_modes)
    workers, finished = forked_workers(max(len(r) for r in rounds)), []
    if coarse is not None and coarse.intervals >= transcription.intervals:
        coarse = None
    total = [sum(len(r) for r in rounds) + (min(workers, REFINED, sum(len(r) for r in rounds)) if coarse else 0)]

    def done(combination: tuple[str, str], solution: OCPSolution, left: int, last_round: bool) -> None:
        finished.append(solution)
        grid = solution.beat.transcription.intervals
        progress(f"crank modes front {combination[0]}, rear {combination[1]}"
                 + (f" at N = {grid}" if coarse is not None else "")
                 + f" ({len(finished)} of {total[0]} done, from the {solution.mode.seed.source}): "
                 f"{_outcome(solution.record)}")
        if 0 < left < workers:   # a core is free while this round's last solves run: re-simulate the reference
            verify_record(free)  # and, in the last round, the best so far (kept if none of those beats it)
            if last_round and grid == transcription.intervals:
                verify_record(_ranked([a for a in finished if a.beat.transcription.intervals == grid])[0])

    def solve_rounds(reference: MechanismStart, grid: Collocation = transcription
                     ) -> dict[tuple[str, str], OCPSolution]:
        solved: dict[tuple[str, str], OCPSolution] = {}
        for number, combinations in enumerate(rounds):
            # the first round starts from the reference, a later one from the earlier answers, the best first,
            # whose wingbeat the motors can drive (then from the reference if none can start it)
            starts = [_start_from(a) for a in _ranked(list(solved.values())) if a.record["converged"]] + [reference]
            problems = []
            for front, rear in combinations:
                mode = _first_that_starts(model, settings, dataclasses.replace(mechanism, front_crank=front,
                                                                               rear_crank=rear), starts)
                if mode is not None:
                    problems.append(((front, rear), PeriodicFlightOCP.of(mode, grid)))
            solved.update(_solve_round(problems, ipopt, workers,
                                       functools.partial(done, last_round=number == len(rounds) - 1)))
        return {c: solved[c] for c in itertools.product(front_modes, rear_modes) if c in solved}   # as asked for

    tried: list[OCPSolution] = []   # every combination solved, on any grid: the record's
    by_combination: dict[tuple[str, str], OCPSolution] = {}
    if coarse is not None:
        compared = solve_rounds(free_start, coarse)
        tried += compared.values()
        problems = refined_on(transcription, model, settings, mechanism, compared, free_start, workers)
        by_combination = _solve_round(problems, ipopt, workers, functools.partial(done, last_round=True))
        if not any(is_verified(verify_record(a)) for a in by_combination.values() if a.record["converged"]):
            progress(f"no combination refined from N = {coarse.intervals} verified: solving every combination at "
                     f"N = {transcription.intervals}")
            tried += by_combination.values()
            total[0] += sum(len(r) for r in rounds)
            by_combination = {}
    if not by_combination:
        by_combination = solve_rounds(free_start)
    if not by_combination:
        raise UserInputError("no crank-mode combination could start from the reference wingbeat")
    solved = list(by_combination.values())
    verify_record(free)
    solution = _best_verified(solved)
    retry = None
    if not is_verified(solution.record) and free_record["converged"]:
        # the mechanism's answer depends on its start (docs/ocp.md): another local free-joint optimum, on a
        # coarser grid, is another start
        grid = retry_reference_grid(free.beat.transcription)
        progress(f"no crank-mode combination verified: solving again from the free-joint optimum at "
                 f"N = {grid.intervals}")
        other, other_record = solve_wingbeat(model, reference_settings, grid, seed, ipopt, verify_solution=False)
        retry = {"reason": "no answer from the free-joint optimum converged and verified",
                 "reference_intervals": grid.intervals, "reference_status": other_record["status"],
                 "reference_specific_power_W_per_kg": other_record["specific_power_W_per_kg"]}
        if other_record["converged"]:
            source = f"free-joint optimum at N = {grid.intervals}"
            total[0] += len(by_combination)
            again = list(solve_rounds(MechanismStart(seed_from_solution(other, source), other.coordinates,
                                                     None)).values())
            solution = _best_verified(solved + again)
            retry["kept_answer_from_retry"] = any(solution is a for a in again)
            solved += again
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
        "combinations_compared_on_intervals": coarse.intervals if coarse is not None else None,
        "combinations": [{"front": r["mechanism_in_the_loop"]["crank_modes"]["front"],
                          "rear": r["mechanism_in_the_loop"]["crank_modes"]["rear"], "status": r["status"],
                          "intervals": r["transcription"]["intervals"],
                          "started_from": r["seed"]["source"],
                          "verified": _verified(r),
                          "why_not_verified": r["verification"].get("failed_checks") if _verified(r) is False
                          else None,
                          "gear_ratios": {k: v["gear_ratio"] for k, v in r["drive"].items()},
                          "specific_power_W_per_kg": r["specific_power_W_per_kg"],
                          "iterations": r["iterations"], "solve_time_s": r["solve_time_s"]}
                         for r in (a.record for a in tried + solved)],
        "retry": retry,
    }
    if records and is_verified(record):   # its stability and what its power hinges on (motor and linkage too)
        add_answer_records(solution)
    if out is not None:   # written only now: an interrupt before this point changes no file
        if free_joint is None:
            write_solution(Path(out) / "free_joints", free, free_record, seed_series)
        write_solution(Path(out), solution, record, seed_series)
    return solution, record


FIRST_ROUND_FRONT_CRANK = "oscillating"
"""The front crank mode whose combinations are solved first, from the free-joint optimum; the others (a
revolving front crank) start from the best of their answers.  A revolving front crank must turn through a
full turn a beat, and through it the free-joint stroke asked about 8x the front motors' current: from there
IPOPT took 108-179 iterations, the first 45-50 to reach a wingbeat they can drive.  From an oscillating
front's answer (a wingbeat the same motors drive, and its gear ratios) it took 64-125 (docs/ocp.md)."""


@dataclasses.dataclass(frozen=True)
class MechanismStart:
    """Where a crank-mode combination starts: the seed (period, morphology, pitch; what it is), the motion
    (None: the seed's sinusoid) and the gear ratios (None: the motor's own)."""

    seed: Seed
    reference: ReferenceMotion | None
    gear_ratios: np.ndarray | None


COARSE_FROM_INTERVALS = 16
"""From this many intervals up, ``solve --mechanism`` compares the crank-mode combinations on half the grid
first (:func:`refined_on`; the times in docs/ocp.md); below it, the combinations at N are already quick."""


def default_coarse_grid(transcription: Collocation, intervals: int | None = None,
                        name: str = "coarse_intervals") -> Collocation | None:
    """The grid ``solve --mechanism`` compares the crank-mode combinations on: ``intervals`` (0: none), or by
    default half of ``transcription``'s from :data:`COARSE_FROM_INTERVALS` up; the same scheme and degree
    (``name``: the argument's name in the one-line refusal of a bad value)."""
    if intervals is None:
        intervals = transcription.intervals // 2 if transcription.intervals >= COARSE_FROM_INTERVALS else 0
    if isinstance(intervals, bool) or not isinstance(intervals, int) or not (
            intervals == 0 or 4 <= intervals < transcription.intervals):
        raise UserInputError(f"{name} {intervals!r} must be 0 (off) or an integer from 4 to "
                             f"{transcription.intervals - 1} (below the {transcription.intervals} intervals)")
    return Collocation(intervals, transcription.degree, transcription.scheme) if intervals else None


REFINED = 1
"""How many of the best combinations compared on the coarse grid are solved on the asked grid: the best
alone runs on both cores (the virtual machine's interval threads); the best two side by side took 163 s
against 111 s from an empty cache at N = 25, the same answer kept (docs/measurements.md)."""


def refined_on(transcription: Collocation, model: FlightModel, settings: FlightOCPSettings,
               mechanism: MechanismSettings, compared: dict[tuple[str, str], OCPSolution], reference: MechanismStart,
               workers: int) -> list[tuple[tuple[str, str], PeriodicFlightOCP]]:
    """The problems on ``transcription`` of the :data:`REFINED` best converged combinations ``compared`` on a
    coarser grid (and at most ``workers``), each from its coarse answer (its wingbeat and gear ratios), else
    from ``reference``."""
    problems = []
    for answer in [a for a in _ranked(list(compared.values())) if a.record["converged"]][:min(workers, REFINED)]:
        modes = answer.mode.crank_modes
        options = dataclasses.replace(mechanism, front_crank=modes["front"], rear_crank=modes["rear"])
        mode = _first_that_starts(model, settings, options, [_start_from(answer), reference])
        if mode is not None:
            problems.append(((modes["front"], modes["rear"]), PeriodicFlightOCP.of(mode, transcription)))
    return problems


def crank_mode_rounds(front_modes: tuple[str, ...], rear_modes: tuple[str, ...]) -> list[list[tuple[str, str]]]:
    """The combinations in the rounds they are solved in: those with a :data:`FIRST_ROUND_FRONT_CRANK` front
    first, then the others (one round when either set is empty)."""
    combinations = list(itertools.product(front_modes, rear_modes))
    first = [c for c in combinations if c[0] == FIRST_ROUND_FRONT_CRANK]
    rest = [c for c in combinations if c[0] != FIRST_ROUND_FRONT_CRANK]
    return [r for r in (first, rest) if r]


def _start_from(solution: OCPSolution) -> MechanismStart:
    """A start at a mechanism answer: its wingbeat (as the flight model's coordinates) and gear ratios."""
    modes = solution.mode.crank_modes
    return MechanismStart(seed_from_solution(solution, f"{modes['front']}/{modes['rear']} mechanism answer"),
                          solution.coordinates, np.asarray(solution.beat.design["gear_ratios"], float))


def _first_that_starts(model: FlightModel, settings: FlightOCPSettings, options: MechanismSettings,
                       starts: list[MechanismStart]) -> MechanismDrive | None:
    """The combination's problem from the first of ``starts`` whose wingbeat its cranks can make (None,
    warned, when none can)."""
    for start in starts:
        try:
            return MechanismDrive(model, settings, start.seed, options, start.reference, start.gear_ratios)
        except ValueError as error:
            reason = error
            LOG.info("crank modes front %s, rear %s cannot start from the %s: %s", options.front_crank,
                     options.rear_crank, start.seed.source, error)
    LOG.warning("crank modes front %s, rear %s skipped: %s", options.front_crank, options.rear_crank, reason)
    return None


def _solve_round(problems: list[tuple[tuple[str, str], PeriodicFlightOCP]], ipopt: IpoptSettings | None,
                 workers: int, on_done: Callable[..., None]) -> dict[tuple[str, str], OCPSolution]:
    """One round's combinations solved side by side; ``on_done(combination, solution, left)`` as each ends
    (``left``: how many of the round are still solving)."""
    if not problems:
        return {}
    left = [len(problems)]

    def finished(index: int, solution: OCPSolution) -> None:
        left[0] -= 1
        on_done(problems[index][0], solution, left[0])

    solutions = solve_side_by_side([ocp for _, ocp in problems], ipopt, finished, workers)
    return dict(zip([combination for combination, _ in problems], solutions, strict=True))


RETRY_MIN_INTERVALS = 6
"""The coarsest grid of the retry's free-joint reference (:func:`retry_reference_grid`)."""


def retry_reference_grid(reference: Collocation) -> Collocation:
    """The grid of the free-joint optimum a mechanism solve starts again from when no answer from the first
    reference verified: half its intervals (twice as many below ``2 RETRY_MIN_INTERVALS``), the same scheme.
    Another grid's optimum is another local optimum near the first, hence another path for IPOPT: in the
    demo's case whose path from the N = 20 optimum ended in a local optimum that failed its re-simulation
    (38 W/kg), the optima at N = 8, 10, 12, 16 and 25 all led to verified answers of 15.86-16.36 W/kg."""
    half = reference.intervals // 2
    intervals = half if half >= RETRY_MIN_INTERVALS else 2 * reference.intervals
    return Collocation(intervals, reference.degree, reference.scheme)


def _best_verified(solutions: list[OCPSolution]) -> OCPSolution:
    """The best converged answer that verifies (re-simulated in order of power until one does), else the best
    converged one."""
    ranked = _ranked(solutions)
    for candidate in ranked:
        if candidate.record["converged"] and is_verified(verify_record(candidate)):
            return candidate
    return ranked[0]


def _ranked(solutions: list[OCPSolution]) -> list[OCPSolution]:
    """Converged first, in order of their objective (the power, by default)."""
    return sorted(solutions, key=lambda a: a.record["objective_value"] if a.record["converged"] else np.inf)


def free_joint_settings(settings: FlightOCPSettings) -> FlightOCPSettings:
    """The free-joint reference's settings for a mechanism problem of ``settings``: the same, minimising the
    power where the mechanism's objective needs the motors (the peak current)."""
    if objective_named(settings.objective).needs is None:
        return settings
    return dataclasses.replace(settings, objective="mean_power")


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
