"""The specific power's sensitivities where the envelope theorem cannot give them: warm re-solves.

The envelope theorem gives the objective's derivative ``dJ*/dp`` exactly (:mod:`robur_opt.ocp.sensitivity`,
checked to 1e-6 against re-solves).  The specific power ``J* / M(S*)`` moves also through the wing's area
``S*`` where the area is free, and the wing's mass with it: at 10 m/s the body mass's specific-power
derivative is -1.77 W/kg per kg with the area held and -3.74 with it free (a heavier body wants a larger,
heavier wing).  The KKT system that would give ``dS*/dp`` is ill-conditioned along the wingbeat's flat
directions (its prediction differs from re-solves by 0.4-13 %), so the answer's largest sensitivities are
re-solved: two warm starts from the optimum at ``p (1 +- step)`` each, a few iterations, on the problem built
once (the constants are its intervals' inputs) and the same compiled library.  Flight-model constants of
free-joint and sinusoid answers only (the mechanism's wing is fixed; an aerodynamic model's own constants are
not in the vehicle file).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from robur_opt.models.parameters import VEHICLE_PARAMETERS
from robur_opt.models.vehicle import total_mass
from robur_opt.ocp.periodic_flight import PeriodicFlightOCP
from robur_opt.ocp.solution import OCPSolution
from robur_opt.ocp.solver import WARM_START_MU_STRATEGY, IpoptSettings, solve_transcribed
from robur_opt.ocp.structured_nlp import TranscribedProblem

RELATIVE_STEP = 1e-3
"""The re-solves' step, relative to the constant (1e-4 absolute for a constant that is zero): at 1e-3 and 1e-4
the slopes agree to 1e-5 on the default answer."""
RESOLVE_TOLERANCE = 1e-10
RESOLVED_TOP = 5
"""How many of an answer's largest sensitivities its record re-solves (the study keeps five)."""


def resolvable(solution: OCPSolution, name: str) -> bool:
    """Whether the constant ``name`` can be moved in the vehicle file and the answer re-solved with it."""
    return not hasattr(solution.mode, "mechanism") and any(p.name == name for p in VEHICLE_PARAMETERS)


def resolved_slopes(solution: OCPSolution, names: list[str], relative_step: float = RELATIVE_STEP
                    ) -> dict[str, dict[str, Any]]:
    """``{name: {"dJ_dp", "dP_dp_W_per_kg", "dS_dp_m2", "step"}}`` (``dS_dp_m2``: how the optimal wing area
    moves, m^2 per unit of the constant) by central differences of warm re-solves, for each
    :func:`resolvable` name; a pair that does not converge gives ``{"failed": reason}``.

    The problem is built once: the constants are its intervals' inputs (the last block of their ``scales``),
    so a moved constant is the same problem with that block moved (the re-solves of a rebuilt problem agree
    with these to the solver's tolerance); the specific power is the integrated mean power over the total
    mass of the moved vehicle at the re-solve's wing area."""
    mode, result = solution.mode, solution.result
    warm = {"w": result.w, "lam_g": result.lam_g, "lam_x": result.lam_x}
    problem, objective = PeriodicFlightOCP.of(mode, solution.beat.transcription).build()
    ipopt = IpoptSettings(compile="cached", tol=RESOLVE_TOLERANCE, mu_strategy=WARM_START_MU_STRATEGY)
    constants = np.asarray(mode.constants, float)
    index = {parameter.name: k for k, parameter in enumerate(VEHICLE_PARAMETERS)}   # K starts with the vehicle's
    parameters = {parameter.name: parameter for parameter in VEHICLE_PARAMETERS}
    area, integrals = int(problem.indices("morphology")[0]), problem.indices("I")
    n_integrals = len(integrals) // solution.beat.transcription.intervals
    out: dict[str, dict[str, Any]] = {}
    for name in names:
        if not resolvable(solution, name):
            continue
        value = float(constants[index[name]])
        step = relative_step * abs(value) or 1e-4
        ends, failure = [], ""
        for sign in (1.0, -1.0):
            moved = constants.copy()
            moved[index[name]] = value + sign * step
            other = solve_transcribed(with_constants(problem, moved), objective, ipopt, warm)
            if not other.converged:
                failure = f"the re-solve at {name} = {value + sign * step:g} did not converge ({other.status})"
                break
            wing_area = float(other.w[area])
            mean_power = float(other.w[integrals].reshape(-1, n_integrals).sum(axis=0)[0])
            mass = float(total_mass(parameters[name].moved(mode.model.config, value + sign * step), wing_area))
            ends.append((other.objective, mean_power / mass, wing_area))
        if failure:
            out[name] = {"failed": failure}
            continue
        (j_plus, p_plus, s_plus), (j_minus, p_minus, s_minus) = ends
        out[name] = {"dJ_dp": (j_plus - j_minus) / (2 * step), "dP_dp_W_per_kg": (p_plus - p_minus) / (2 * step),
                     "dS_dp_m2": (s_plus - s_minus) / (2 * step), "step": step}
    return out


def with_constants(problem: TranscribedProblem, constants: np.ndarray) -> TranscribedProblem:
    """A copy of the transcribed ``problem`` whose intervals take ``constants`` as their ``K``."""
    blocks = []
    for block in problem.local_blocks:
        scales = np.array(block.scales, float)
        scales[len(scales) - len(constants):] = constants
        blocks.append(dataclasses.replace(block, scales=scales))
    return dataclasses.replace(problem, local_blocks=blocks)
