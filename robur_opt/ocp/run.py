"""One periodic solve from a seed to verified files: build, solve, decode, verify, record."""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.control.beat_to_beat import beat_to_beat_stability
from robur_opt.errors import UserInputError
from robur_opt.io import first_difference
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.wingbeat import genes_as_dict, stroke_top_time
from robur_opt.runtime import import_beside, mumps_pivot_order, start_pending_builds
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP, Seed
from robur_opt.ocp.solve_files import read_solve_set
from robur_opt.ocp.solution import OCPSolution, decode, prefetch_wingbeat_png, solution_record, write_solution
from robur_opt.ocp.solver import WARM_START_MU_STRATEGY, IpoptSettings, solve_transcribed
from robur_opt.ocp.resimulation import BodyResimulation
from robur_opt.ocp.resolve_check import RESOLVED_TOP, resolved_slopes
from robur_opt.ocp.sensitivity import (
    bound_sensitivities, limit_sensitivities, parameter_sensitivities, wing_area_moves,
)
from robur_opt.ocp.stability import floquet_stability
from robur_opt.ocp.verification import verify
from robur_opt.simulation.wind_tunnel import wind_tunnel

LOG = logging.getLogger(__name__)


def seed_record(model: FlightModel, seed: Seed, speed: float) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """What the seed was and its power under the same model (flight simulation and, at its trim pitch,
    the wind tunnel), and its one-period series for the figures."""
    tunnel = wind_tunnel(model, seed.genes, speed, seed.pitch_rad)
    mass = tunnel.weight_N / model.gravity
    info = {"source": seed.source, "params": genes_as_dict(seed.genes), "pitch_rad": seed.pitch_rad,
            "specific_power_W_per_kg": seed.specific_power_W_per_kg,
            "wind_tunnel_specific_power_W_per_kg": tunnel.mean_power_W / mass,
            "wind_tunnel_lift_to_weight": tunnel.lift_N / tunnel.weight_N}
    series = dict(tunnel.series)
    shift = int(round(stroke_top_time(len(series["t"]))))  # in samples: the OCP's t = 0 is the top of the stroke
    for key in ("q", "qdot", "tau"):
        series[key] = np.roll(series[key], -shift, axis=0)
    return info, series


def solve_wingbeat(
    model: FlightModel, settings: FlightOCPSettings, transcription: Collocation, seed: Seed,
    ipopt: IpoptSettings | None = None, warm_start: dict[str, np.ndarray] | None = None,
    out: Path | None = None, verify_solution: bool = True, stability: bool = False,
) -> tuple[OCPSolution, dict[str, Any]]:
    """Solve one periodic wingbeat; write its files into ``out`` when given (also when it failed);
    ``stability``: add the open-loop Floquet record of a verified answer (:mod:`robur_opt.ocp.stability`) and
    its parameter sensitivities (:mod:`robur_opt.ocp.sensitivity`)."""
    return solve_ocp(PeriodicFlightOCP(model, settings, transcription, seed), ipopt, warm_start, out, verify_solution,
                     stability=stability)


def solve_ocp(ocp: PeriodicFlightOCP, ipopt: IpoptSettings | None = None,
              warm_start: dict[str, np.ndarray] | None = None, out: Path | None = None,
              verify_solution: bool = True, built: tuple[Any, Any, float] | None = None, stability: bool = False
              ) -> tuple[OCPSolution, dict[str, Any]]:
    """Build, solve, decode, verify and record any periodic flight problem (free joints or mechanism).

    ``built``: ``(problem, objective)`` of ``ocp.build()`` and its time [s], when the caller built it already."""
    ipopt = problem_ipopt_settings(ocp, ipopt, warm_start is not None)
    model, settings, seed = ocp.model, ocp.settings, ocp.seed
    build_start = time.perf_counter()
    problem, objective = ocp.build() if built is None else built[:2]
    problem_build_time = time.perf_counter() - build_start if built is None else built[2]
    if warm_start is not None and "problem" in warm_start:
        difference = first_difference(warm_start_identity(ocp), warm_start["problem"])
        if difference:
            raise UserInputError(f"--warm-start {warm_start.get('source', '')}: solved another problem: {difference}")
    if warm_start is not None and len(warm_start["w"]) != problem.size:
        raise UserInputError(f"warm start has {len(warm_start['w'])} variables but this problem has {problem.size}: "
                             "it must come from a solve with the same mode, N, degree and scheme")
    if verify_solution:   # what the verification integrates with, imported and compiled beside IPOPT
        import_beside("scipy.integrate")
        if ocp.mode.body_is_free:
            model.compile_body_acceleration_beside()
    result = solve_transcribed(problem, objective, ipopt, warm_start)
    solution = decode(ocp, problem, result)
    seed_info, seed_series = seed_record(model, seed, settings.speed_m_s)
    if out is not None:   # the figure needs the decoded answer only: drawn on the other core while this verifies
        prefetch_wingbeat_png(solution, seed_series)
    if result.converged and verify_solution:
        verification = verify(solution)
    else:
        verification = {"passed": False, "periodicity_residual": float("nan"),
                        "resimulated_specific_power_W_per_kg": float("nan"),
                        "message": "not verified: the solve did not converge" if not result.converged else
                        NOT_YET_VERIFIED}
    solver_settings = {**ipopt.as_dict(), "settings": asdict(settings)}
    record = solution_record(solution, seed_info, verification, solver_settings)
    # build_time_s counts the whole build (the transcription too, which it used to leave out)
    record["nlp_build_time_s"] = record["build_time_s"]
    record["problem_build_time_s"] = problem_build_time
    record["build_time_s"] = problem_build_time + record["nlp_build_time_s"]
    solution.record = record
    if stability and verification.get("passed"):   # records beside the answer, never changing it
        add_answer_records(solution)
    if not result.converged:
        LOG.warning("IPOPT did not converge (%s); last iterate saved, marked unconverged; violated: %s",
                    result.status, ", ".join(record["violated_groups"]) or "none above 1e-4")
    if out is not None:
        write_solution(Path(out), solution, record, seed_series)
    start_pending_builds()   # a library this solve's first use asked for: built from now on
    return solution, record


def add_answer_records(solution: OCPSolution) -> None:
    """Add to a verified answer's record its open-loop stability (``stability``; its ``closed_loop`` with the
    LQR's beat-to-beat gains, :mod:`robur_opt.control.beat_to_beat`) and what its objective
    hinges on (``sensitivity``: every named constant and every active bound of its global variables).  A
    solution solved in another process gets its problem built again here (the same layout)."""
    if solution.problem is None:
        solution.problem = PeriodicFlightOCP.of(solution.mode, solution.beat.transcription).build()[0]
    record = solution.record
    record["stability"] = floquet_stability(solution)
    if record["stability"]["computed"]:   # and with a beat-to-beat feedback closing the body's loop
        open_loop = (np.array(record["stability"]["monodromy"]), BodyResimulation(solution).start_state())
        record["stability"]["closed_loop"] = beat_to_beat_stability(solution, open_loop=open_loop)
    parameters = parameter_sensitivities(solution)
    if wing_area_moves(solution):   # the specific power also moves through the free area: re-solve the largest
        top = parameters[:RESOLVED_TOP]
        resolved = resolved_slopes(solution, [row["name"] for row in top])
        for row in top:
            if row["name"] in resolved:
                slopes = resolved[row["name"]]
                row["dP_dp_resolved_W_per_kg"] = slopes.get("dP_dp_W_per_kg", float("nan"))
                row["dJ_dp_resolved"] = slopes.get("dJ_dp", float("nan"))
                row["dS_dp_resolved_m2"] = slopes.get("dS_dp_m2", float("nan"))
                if "failed" in slopes:
                    row["resolve_failed"] = slopes["failed"]
    record["sensitivity"] = {"method": "envelope theorem: dJ/dp = lam_g' dg/dp at the optimum; a bound's: -lam_x; "
                                       "with the wing's area free, the largest specific-power slopes also by warm "
                                       "re-solves (dP_dp_resolved_W_per_kg: the area's own shift counted)",
                             "objective_unit": record["objective_unit"],
                             "parameters": parameters,
                             "active_bounds": bound_sensitivities(solution),
                             "motor_ratings": limit_sensitivities(solution)}


def problem_ipopt_settings(ocp: PeriodicFlightOCP, ipopt: IpoptSettings | None = None,
                           warm: bool = False) -> IpoptSettings:
    """``ipopt`` with what it leaves to the problem filled in: the compile policy (``auto``), MUMPS's ordering
    (``FlightMode.mumps_compressed_ordering``, unless ``extra`` sets ``mumps_pivot_order``; also where MUMPS
    is the fallback) and the barrier strategy (``mu_strategy`` None: the mode's ``cold_start_mu_strategy``
    from a seed, :data:`robur_opt.ocp.solver.WARM_START_MU_STRATEGY` when ``warm``)."""
    ipopt = ipopt or IpoptSettings()
    ipopt = dataclasses.replace(ipopt, compile=ocp.compile_policy(ipopt.compile))
    if "mumps_pivot_order" not in ipopt.extra:
        order = mumps_pivot_order(ocp.mode.mumps_compressed_ordering)
        ipopt = dataclasses.replace(ipopt, extra={**ipopt.extra, "mumps_pivot_order": order})
    if ipopt.mu_strategy is None:
        ipopt = dataclasses.replace(ipopt, mu_strategy=WARM_START_MU_STRATEGY if warm
                                    else ocp.mode.cold_start_mu_strategy)
    return ipopt


NOT_YET_VERIFIED = "skipped"
"""The verification message of a converged solve made with ``verify_solution=False``."""


def verify_record(solution: OCPSolution) -> dict[str, Any]:
    """Verify a converged solve made with ``verify_solution=False`` (see :func:`solve_ocp`) into its record:
    for a caller that solves several candidates and verifies only the one it keeps.  Returns the record."""
    record = solution.record
    if record["converged"] and record["verification"].get("message") == NOT_YET_VERIFIED:
        record["verification"] = verify(solution)
    return record


def warm_start_identity(ocp: PeriodicFlightOCP) -> dict[str, Any]:
    """What a warm start must share with the problem it starts (beyond the vector lengths): the mode and
    the transcription, as ``solution.json`` records them."""
    return {"mode": ocp.mode.record_mode, "objective_name": ocp.settings.objective,
            "sinusoidal_joints": ocp.settings.sinusoidal_joints,
            "free_morphology": ocp.settings.free_morphology, "folding": ocp.settings.folding,
            "transcription": {"scheme": ocp.transcription.scheme, "degree": ocp.transcription.degree,
                              "intervals": ocp.transcription.intervals}}


def warm_start_from(folder: Path) -> dict[str, Any]:
    """Primal and dual values saved by a previous solve (``ocp_solution.npz``), with what that solve was
    (from its ``solution.json``, written in the same set and cross-checked with it:
    :func:`robur_opt.ocp.solve_files.read_solve_set`) so that a start from another problem is refused."""
    folder = Path(folder)
    if not (folder / "ocp_solution.npz").exists():
        raise UserInputError(f"--warm-start {folder}: no ocp_solution.npz; it must name a robur-opt solve output "
                             "folder")
    solve = read_solve_set(folder, "--warm-start")
    record, arrays = solve.record, solve.ocp
    problem = {key: record.get(key) for key in ("mode", "sinusoidal_joints", "free_morphology", "folding",
                                                "transcription")}
    problem["objective_name"] = record.get("objective_name", "mean_power")   # what solves before it minimised
    return {**{k: arrays[k] for k in ("w", "lam_g", "lam_x")}, "problem": problem, "source": str(folder)}
