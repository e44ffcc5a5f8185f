"""A sweep over speed: each speed solved from its own seed and by continuation from the previous speed's
answer, the better verified one kept.

Neither start wins everywhere (docs/measurements.md): the seed's solve is usually a little better, but at
low speed continuation was better by more.  The starts from the seeds are independent, so every speed's
runs first, side by side (:mod:`robur_opt.ocp.side_by_side`); the continuations follow, speed by speed.  Both
are solved without
verification; the candidates are ranked (converged first, then the lower power) and re-simulated in that
order until one verifies, so a sweep re-simulates once per speed when its best candidate holds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from robur_opt.models.dynamics import FlightModel
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP, Seed
from robur_opt.ocp.run import solve_wingbeat, verify_record
from robur_opt.ocp.side_by_side import solve_side_by_side
from robur_opt.ocp.solution import OCPSolution, is_verified
from robur_opt.ocp.solver import IpoptSettings

SWEEP_STARTS = ("seed", "continuation")
"""Where a sweep point's answer started: its own seed, or the previous speed's answer."""


@dataclass
class SweepProblem:
    """What one speed of a sweep solves."""

    settings: FlightOCPSettings
    transcription: Collocation
    seed: Seed
    ipopt: IpoptSettings | None = None


@dataclass
class SweepPoint:
    """One speed's kept answer."""

    speed_m_s: float
    problem: SweepProblem
    solution: OCPSolution

    @property
    def record(self) -> dict[str, Any]:
        """The kept answer's ``solution.json`` content (its ``start`` and ``sweep_candidates`` included)."""
        return self.solution.record

    @property
    def start(self) -> str:
        """Where the kept answer started (:data:`SWEEP_STARTS`)."""
        return self.record["start"]


def _rank(solution: OCPSolution) -> tuple[bool, float]:
    power = solution.record["specific_power_W_per_kg"]
    return not solution.record["converged"], power if math.isfinite(power) else math.inf


def speed_sweep(model: FlightModel, speeds_m_s: Iterable[float], problem_at: Callable[[float], SweepProblem],
                on_point: Callable[[SweepPoint], None] | None = None) -> list[SweepPoint]:
    """Solve ``problem_at(speed)`` at each speed in increasing order, from its seed and (after the first
    converged speed) by continuation from the previous answer (a neighbour warm start, primal and dual);
    keep the better verified one, else the better failed one.  The kept record says where it started
    (``start``) and what each start gave (``sweep_candidates``: start, converged, iterations, power, verified;
    a candidate ranked below the kept one is not re-simulated, so its ``verified`` is false).  ``on_point``
    is called as each speed ends (to write its files).

    Returns
    -------
    list[SweepPoint]: one per speed, in increasing speed.
    """
    points: list[SweepPoint] = []
    previous: OCPSolution | None = None
    speeds = sorted(float(v) for v in speeds_m_s)
    problems = [problem_at(speed) for speed in speeds]
    # every speed's start from its own seed is independent of the others: solved side by side first
    from_seed = solve_side_by_side([PeriodicFlightOCP(model, p.settings, p.transcription, p.seed) for p in problems],
                                   [p.ipopt for p in problems])
    for speed, problem, seeded in zip(speeds, problems, from_seed):
        candidates = [(seeded, "seed")]
        if previous is not None and previous.record["converged"]:
            result = previous.result
            warm = {"w": result.w, "lam_g": result.lam_g, "lam_x": result.lam_x, "neighbour": True}
            candidates.append((solve_wingbeat(model, problem.settings, problem.transcription, problem.seed,
                                              problem.ipopt, warm, verify_solution=False)[0], "continuation"))
        candidates.sort(key=lambda candidate: _rank(candidate[0]))
        kept = candidates[0]
        for solution, start in candidates:
            if is_verified(verify_record(solution)):
                kept = (solution, start)
                break
        solution, start = kept
        solution.record["start"] = start
        solution.record["sweep_candidates"] = [
            {"start": name, "converged": candidate.record["converged"], "iterations": candidate.record["iterations"],
             "specific_power_W_per_kg": candidate.record["specific_power_W_per_kg"],
             "verified": is_verified(candidate.record)} for candidate, name in candidates]
        point = SweepPoint(speed, problem, solution)
        points.append(point)
        previous = solution
        if on_point is not None:
            on_point(point)
    return points
