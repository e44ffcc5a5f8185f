"""The study's stages for one run: each takes the record of the stage before and returns its own, a JSON-able
dict with the answer (``found``, ``verified``, ``specific_power_W_per_kg``, ``genes``, ``morphology``,
``frequency_Hz``, ``amplitudes_deg``), where it came from (``source``), why it failed (``note``) and every
attempt.  A failed attempt is recorded as failed and never becomes the answer."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.ga.checkpoint import load_checkpoint_meta
from robur_opt.ga.executor import make_executor
from robur_opt.ga.genome import flight_genome_bounds
from robur_opt.ga.objectives import OBJECTIVE_NAMES, FlightProblemSpec
from robur_opt.ga.outputs import write_run_outputs
from robur_opt.ga.run import RunSettings, evolve
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.wingbeat import GENE_NAMES, gene_bounds
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_run import solve_mechanism_wingbeat
from robur_opt.ocp.mechanism_settings import CRANK_MODES, MechanismSettings
from robur_opt.ocp.periodic_flight import FlightOCPSettings, Seed
from robur_opt.ocp.run import add_answer_records, solve_wingbeat
from robur_opt.ocp.seed import trim_pitch
from robur_opt.ocp.solution import OCPSolution
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.study.settings import StudySettings, StudyTask

AMPLITUDE_GENES = ("dihedral_amplitude_rad", "shoulder_incidence_amplitude_rad", "wrist_sweep_amplitude_rad",
                   "wrist_incidence_amplitude_rad")
AMPLITUDE_COLUMNS = tuple(name.replace("_rad", "_deg") for name in AMPLITUDE_GENES)
SAME_OPTIMUM = 1e-4   # relative power difference below which two polished sinusoids are one start


def _answer(stage: str, found: bool, verified: bool, power: float, genes: np.ndarray | None,
            morphology: np.ndarray | None, frequency: float, amplitudes_rad: np.ndarray | None, source: str,
            note: str = "", **more: Any) -> dict[str, Any]:
    return {"stage": stage, "found": found, "verified": verified, "specific_power_W_per_kg": power,
            "genes": None if genes is None else [float(g) for g in genes],
            "morphology": None if morphology is None else [float(m) for m in morphology],
            "frequency_Hz": frequency,
            "amplitudes_deg": None if amplitudes_rad is None else
            dict(zip(AMPLITUDE_COLUMNS, (math.degrees(float(a)) for a in amplitudes_rad))),
            "source": source, "note": note, **more}


SENSITIVITIES_KEPT = 5


def answer_summary(record: dict[str, Any]) -> dict[str, Any]:
    """What the study keeps of an answer's records: the open- and closed-loop (beat-to-beat LQR) spectral
    radii (None where not computed), its :data:`SENSITIVITIES_KEPT` largest elasticities (with their
    re-solved specific-power slopes where the wing is free) and its active bounds' costs."""
    stability, sensitivity = record.get("stability", {}), record.get("sensitivity", {})
    closed = stability.get("closed_loop", {})
    return {"spectral_radius_open_loop": stability.get("spectral_radius") if stability.get("computed") else None,
            "spectral_radius_closed_loop": closed.get("spectral_radius") if closed.get("computed") else None,
            "sensitivities": [{k: row[k] for k in ("name", "elasticity", "dP_dp_W_per_kg", "dP_dp_resolved_W_per_kg")
                               if k in row}
                              for row in sensitivity.get("parameters", [])[:SENSITIVITIES_KEPT]],
            "bound_costs": [{k: row[k] for k in ("name", "value", "dP_dbound_W_per_kg")}
                            for row in sensitivity.get("active_bounds", [])]}


def _failed(stage: str, note: str, **more: Any) -> dict[str, Any]:
    return _answer(stage, False, False, float("nan"), None, None, float("nan"), None, "", note, **more)


def ga_stage(task: StudyTask, settings: StudySettings, folder: Path, threads: int, log: Any) -> dict[str, Any]:
    """The GA run (checkpointed in ``folder``, resumed from it), its archive files there, and its answer."""
    spec = FlightProblemSpec(task.speed_m_s, task.folding, settings.mechanism_check, settings.config_path,
                             settings.overrides, threads)
    problem = spec.build()
    lower, upper = flight_genome_bounds(problem.config, task.folding)
    run_settings = RunSettings(settings.population, settings.generations, task.run, tuple(settings.epsilon))
    identity = {"speed_m_s": task.speed_m_s, "folding": task.folding, **settings.identity("ga")}
    executor = make_executor("inprocess", spec)
    try:
        result = evolve(executor, lower, upper, run_settings, checkpoint_folder=folder,
                        resume=load_checkpoint_meta(folder) is not None, run_identity=identity, log=log)
    finally:
        executor.close()
    write_run_outputs(result, folder, GENE_NAMES, OBJECTIVE_NAMES,
                      {"speed_m_s": task.speed_m_s, "folding": task.folding, "seed": task.run,
                       "title": f"V = {task.speed_m_s:g} m/s, {'folding' if task.folding else 'no folding'}, "
                                f"seed {task.run}"})
    X, F = result.archive_X, result.archive_F
    level = np.flatnonzero(F[:, 0] <= settings.horizontality_tolerance_m) if len(F) else np.array([], int)
    if level.size:
        order = level[np.argsort(F[level, 1])]
        why = f"lowest power within {settings.horizontality_tolerance_m:g} m of level"
    else:
        order = np.argsort(F[:, 0]) if len(F) else np.array([], int)
        why = f"most level (none within {settings.horizontality_tolerance_m:g} m)"
    candidates = [{"member": int(i), "genes": [float(g) for g in X[i]], "horizontality_m": float(F[i, 0]),
                   "specific_power_W_per_kg": float(F[i, 1]), "why": why} for i in order[:settings.polish_members]]
    extra = {"candidates": candidates, "archive_size": int(len(F)), "evaluations": int(result.evaluations)}
    if not level.size:
        return {**_failed("ga", f"no archive member within {settings.horizontality_tolerance_m:g} m of level flight"),
                **extra}
    best = order[0]
    return _answer("ga", True, False, float(F[best, 1]), X[best], X[best, 0:2], float(X[best, 2]),
                   X[best, [GENE_NAMES.index(n) for n in AMPLITUDE_GENES]], f"archive member {int(best)}",
                   horizontality_m=float(F[best, 0]), **extra)


def _trajectory_amplitudes(solution: OCPSolution) -> np.ndarray:
    """Half the peak-to-peak range of each joint over the period [rad]."""
    q = solution.dense["q"]
    return (q.max(axis=0) - q.min(axis=0)) / 2.0


def _attempt(solution: OCPSolution, record: dict[str, Any], start: str) -> dict[str, Any]:
    return {"start": start, "status": record["status"], "converged": bool(record["converged"]),
            "verified": bool(solution.verified), "specific_power_W_per_kg": float(record["specific_power_W_per_kg"]),
            "iterations": int(record["iterations"]), "solve_time_s": float(record["solve_time_s"])}


def polish_stage(task: StudyTask, settings: StudySettings, model: FlightModel, ga: dict[str, Any],
                 ipopt: IpoptSettings) -> dict[str, Any]:
    """Each GA candidate polished by the best-sinusoid NLP; the best verified kept."""
    problem = FlightOCPSettings(task.speed_m_s, folding=task.folding, sinusoidal_joints=True,
                                free_morphology=settings.free_morphology)
    transcription = Collocation(settings.intervals, 3, "radau")
    attempts, best = [], None
    lower, upper = gene_bounds(model.config)
    for candidate in ga["candidates"]:
        genes = np.array(candidate["genes"])
        seed = Seed(genes, trim_pitch(model, genes, task.speed_m_s), f"GA archive member {candidate['member']}",
                    candidate["specific_power_W_per_kg"], task.speed_m_s, task.folding)
        solution, record = solve_wingbeat(model, problem, transcription, seed, ipopt)
        attempt = {**_attempt(solution, record, seed.source), "member": candidate["member"],
                   "ga_specific_power_W_per_kg": candidate["specific_power_W_per_kg"]}
        if solution.verified:   # IPOPT may end a hair outside a gene's bound (its bound relaxation)
            polished = np.clip(solution.sinusoid_genes, lower, upper)
            attempt.update(genes=[float(g) for g in polished], pitch_rad=float(solution.pitch_rad))
            if best is None or attempt["specific_power_W_per_kg"] < best["specific_power_W_per_kg"]:
                best = attempt
        attempts.append(attempt)
    if best is None:
        why = "no GA candidate" if not attempts else "no polished candidate converged and verified"
        return _failed("sinusoid", why, attempts=attempts)
    genes = np.array(best["genes"])
    return _answer("sinusoid", True, True, best["specific_power_W_per_kg"], genes, genes[0:2], float(genes[2]),
                   genes[[GENE_NAMES.index(n) for n in AMPLITUDE_GENES]], f"polished {best['start']}",
                   attempts=attempts, pitch_rad=best["pitch_rad"])


def ocp_starts(polished: dict[str, Any], count: int) -> list[dict[str, Any]]:
    """The ``count`` best verified polished sinusoids that are distinct optima (by power)."""
    verified = sorted((a for a in polished.get("attempts", []) if a["verified"]),
                      key=lambda a: a["specific_power_W_per_kg"])
    starts: list[dict[str, Any]] = []
    for attempt in verified:
        power = attempt["specific_power_W_per_kg"]
        if all(abs(power - s["specific_power_W_per_kg"]) > SAME_OPTIMUM * s["specific_power_W_per_kg"] for s in starts):
            starts.append(attempt)
        if len(starts) == count:
            break
    return starts


def ocp_stage(task: StudyTask, settings: StudySettings, model: FlightModel, polished: dict[str, Any],
              ipopt: IpoptSettings) -> tuple[dict[str, Any], tuple[OCPSolution, dict[str, Any]] | None]:
    """The free-joint OCP from the best distinct polished sinusoids; the best verified kept (with the
    solution, for the mechanism stage)."""
    attempts, best, kept = [], None, None
    for start in ocp_starts(polished, settings.ocp_starts):
        seed = Seed(np.array(start["genes"]), start["pitch_rad"], f"polished sinusoid from {start['start']}",
                    start["specific_power_W_per_kg"], task.speed_m_s, task.folding)
        solution, record = _free_joints(task, settings, model, seed, ipopt)
        attempt = {**_attempt(solution, record, seed.source), "seed_genes": start["genes"],
                   "seed_pitch_rad": start["pitch_rad"]}
        attempts.append(attempt)
        if solution.verified and (best is None or attempt["specific_power_W_per_kg"] < best["specific_power_W_per_kg"]):
            best, kept = attempt, (solution, record)
    if best is None:
        why = "no verified polished sinusoid to start from" if not attempts else "no start converged and verified"
        return _failed("ocp", why, attempts=attempts), None
    solution = kept[0]
    add_answer_records(solution)   # its stability and what its power hinges on, beside the answer
    return _answer("ocp", True, True, best["specific_power_W_per_kg"], None, solution.morphology,
                   solution.frequency_hz, _trajectory_amplitudes(solution), f"from {best['start']}",
                   attempts=attempts, seed_genes=best["seed_genes"], seed_pitch_rad=best["seed_pitch_rad"],
                   **answer_summary(solution.record)), kept


def _free_joints(task: StudyTask, settings: StudySettings, model: FlightModel, seed: Seed,
                 ipopt: IpoptSettings) -> tuple[OCPSolution, dict[str, Any]]:
    """The OCP stage's solve: the free-joint periodic OCP from ``seed``."""
    problem = FlightOCPSettings(task.speed_m_s, folding=task.folding, free_morphology=settings.free_morphology)
    return solve_wingbeat(model, problem, Collocation(settings.intervals, 3, "radau"), seed, ipopt)


def mechanism_stage(task: StudyTask, settings: StudySettings, model: FlightModel, ocp: dict[str, Any],
                    free_joint: tuple[OCPSolution, dict[str, Any]] | None, ipopt: IpoptSettings) -> dict[str, Any]:
    """The mechanism in the loop (every crank-mode combination) from the OCP answer's start; power electrical.

    ``free_joint``: the OCP stage's answer when this process solved it; a resumed run has only its record, so
    it is solved again from the recorded start, the same solve, so the same reference either way."""
    if not ocp["verified"]:
        return _failed("mechanism", "the OCP stage found no verified answer to start from")
    seed = Seed(np.array(ocp["seed_genes"]), ocp["seed_pitch_rad"], ocp["source"], float("nan"),
                task.speed_m_s, task.folding)
    if free_joint is None:
        free_joint = _free_joints(task, settings, model, seed, ipopt)
        if not free_joint[0].verified:
            return _failed("mechanism", "the OCP stage's answer, solved again, did not verify")
    problem = FlightOCPSettings(task.speed_m_s, folding=task.folding)
    solution, record = solve_mechanism_wingbeat(model, problem, Collocation(settings.mechanism_intervals, 3, "radau"),
                                                seed, MechanismSettings(), ipopt, None, CRANK_MODES, CRANK_MODES,
                                                free_joint)
    combinations = record["mechanism_cost"]["combinations"]
    if not solution.verified:
        return _failed("mechanism", "no crank-mode combination converged and verified", combinations=combinations)
    modes = record["mechanism_in_the_loop"]["crank_modes"]
    return _answer("mechanism", True, True, float(record["specific_power_W_per_kg"]), None, solution.morphology,
                   solution.frequency_hz, _trajectory_amplitudes(solution),
                   f"crank modes front {modes['front']}, rear {modes['rear']} (electrical power)",
                   combinations=combinations, drive=record["drive"])
