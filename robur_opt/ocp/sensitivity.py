"""What does the optimum hinge on?  The derivative of the optimal objective with respect to every named
constant of the model (:mod:`robur_opt.models.parameters`, and the motor's and the mechanism's), from the
solver's multipliers at the optimum and without a re-solve (the envelope theorem).

The objective ``J*(p) = min_w f(w)`` subject to ``g(w; p)`` within its bounds, with CasADi's Lagrangian
``L = f + lam_g' g + lam_x' w``, has ``dJ*/dp = dL/dp = lam_g' dg/dp`` at the optimum (``f`` and the bounds do
not depend on the constants; only the collocation intervals' equations do, through their ``K``).  Each
interval's term is one reverse-mode derivative of its own Function; their sum is exact to the solver's
tolerance.  Reported per parameter: ``dJ/dp`` in the objective's unit, the specific power's derivative (the
mass's own dependence on the parameter included) and the elasticity ``(p / J) dJ/dp`` (% per %).
"""

from __future__ import annotations

import copy
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.models.parameters import Parameter
from robur_opt.models.vehicle import total_mass
from robur_opt.ocp.solution import OCPSolution


def named_parameters(solution: OCPSolution) -> list[Parameter]:
    """The named parameters of the solution's constants ``K``, in order (the flight model's, then the
    drive's where the mechanism is in the loop)."""
    mode = solution.mode
    parameters = list(mode.model.parameters.parameters)
    drive = getattr(mode, "drive_parameters", None)
    return parameters + (list(drive.parameters) if drive is not None else [])


def objective_gradient(solution: OCPSolution) -> np.ndarray:
    """``dJ*/dK`` at the solution (one value per named parameter, :func:`named_parameters` order)."""
    problem, result = solution.problem, solution.result
    if problem is None:
        raise ValueError("the solution carries no transcribed problem (it was solved in another process)")
    blocks = problem.local_blocks
    function = blocks[0].function
    z, timing, p, scales = function.sx_in()
    lam = ca.SX.sym("lam", function.size1_out(0))
    gradient = ca.Function("interval_parameter_gradient", [z, timing, p, scales, lam],
                           [ca.gradient(ca.dot(lam, function(z, timing, p, scales)), scales)])
    w_scaled = result.w / np.concatenate(problem.w_scale)
    lam_scaled = result.lam_g * problem.constraint_scale()   # the multipliers of the scaled rows
    rows = function.size1_out(0)
    total = np.zeros(function.size1_in(3))
    for k, block in enumerate(blocks):
        total += np.asarray(gradient(w_scaled[block.z_indices], block.timing, w_scaled[block.p_indices],
                                     block.scales, lam_scaled[k * rows:(k + 1) * rows])).ravel()
    n = len(solution.mode.constants)
    return total[len(total) - n:]   # the constants are the scales input's last block


def parameter_sensitivities(solution: OCPSolution) -> list[dict[str, Any]]:
    """One row per named parameter: ``name``, ``unit``, ``value``, ``dJ_dp`` (the objective's unit per the
    parameter's), ``dP_dp_W_per_kg`` (the specific power's, the mass's dependence included), ``elasticity``
    (% per %), sorted by the elasticity's magnitude.  Raises ``ValueError`` for a solve that did not
    converge."""
    if not solution.result.converged:
        raise ValueError("sensitivities of an unconverged solve mean nothing")
    mode, result = solution.mode, solution.result
    gradient = objective_gradient(solution)
    values = mode.constants
    mass = solution.total_mass_kg
    power = solution.mean_power_W
    rows = []
    for parameter, value, derivative in zip(named_parameters(solution), values, gradient):
        mass_slope = _mass_slope(mode.model.config, parameter, float(solution.morphology[0]))
        specific = derivative / mass - power / mass**2 * mass_slope
        rows.append({"name": parameter.name, "unit": parameter.unit, "value": float(value),
                     "dJ_dp": float(derivative), "dP_dp_W_per_kg": float(specific),
                     "elasticity": float(value * derivative / result.objective) if result.objective else float("nan")})
    return sorted(rows, key=lambda row: -abs(row["elasticity"]) if np.isfinite(row["elasticity"]) else 0.0)


def _mass_slope(config: dict[str, Any], parameter: Parameter, wing_area: float) -> float:
    """d(total mass)/d(parameter) by a central difference of :func:`total_mass` (zero where the parameter is
    not in the vehicle's config or does not weigh)."""
    if parameter.section not in config or parameter.key not in config[parameter.section]:
        return 0.0
    value = parameter.value(config)
    step = 1e-6 * max(abs(value), 1e-3)
    masses = []
    for sign in (1.0, -1.0):
        changed = copy.deepcopy(config)
        if parameter.index is None:
            changed[parameter.section][parameter.key] = value + sign * step
        else:
            entries = list(changed[parameter.section][parameter.key])
            entries[parameter.index] = value + sign * step
            changed[parameter.section][parameter.key] = entries
        masses.append(float(total_mass(changed, wing_area)))
    return (masses[0] - masses[1]) / (2.0 * step)
