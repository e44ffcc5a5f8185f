"""What does the optimum hinge on?  The derivative of the optimal objective with respect to every named
constant of the model (:mod:`robur_opt.models.parameters`, and the motor's and the mechanism's), from the
solver's multipliers at the optimum and without a re-solve (the envelope theorem).

The objective ``J*(p) = min_w f(w)`` subject to ``g(w; p)`` within its bounds, with CasADi's Lagrangian
``L = f + lam_g' g + lam_x' w``, has ``dJ*/dp = dL/dp = lam_g' dg/dp`` at the optimum (``f`` and the bounds do
not depend on the constants; only the collocation intervals' equations do, through their ``K``).  Each
interval's term is one reverse-mode derivative of its own Function; their sum is exact to the solver's
tolerance.  Reported per parameter: ``dJ/dp`` in the objective's unit, the specific power's derivative (the
mass's own dependence on the parameter included) and the elasticity ``(p / J) dJ/dp`` (% per %).

The specific power ``J* / M(S*)`` is not the objective: where the wing's area ``S*`` is free and off its
bounds it moves with the constant too, and its mass with it, which the envelope theorem does not give (a
primal sensitivity; the KKT system at the optimum is ill-conditioned along the wingbeat's flat directions
here).  Its derivative is then reported with the area held as solved (``dP_dp_basis``); warm re-solves with
the area free differ by up to 10-20 % on some constants (benchmarks/stability_and_sensitivity.py).  A bound of
the area itself moves the area with it, so its cost counts the wing's mass exactly.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.models.parameters import Parameter
from robur_opt.models.vehicle import total_mass
from robur_opt.ocp.periodic_flight import PeriodicFlightOCP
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
    basis = specific_power_basis(solution)
    rows = []
    for parameter, value, derivative in zip(named_parameters(solution), values, gradient):
        mass_slope = _mass_slope(mode.model.config, parameter, float(solution.morphology[0]))
        specific = derivative / mass - power / mass**2 * mass_slope
        rows.append({"name": parameter.name, "unit": parameter.unit, "value": float(value),
                     "dJ_dp": float(derivative), "dP_dp_W_per_kg": float(specific), "dP_dp_basis": basis,
                     "elasticity": float(value * derivative / result.objective) if result.objective else float("nan")})
    return sorted(rows, key=lambda row: -abs(row["elasticity"]) if np.isfinite(row["elasticity"]) else 0.0)


EXACT = "exact (the wing's area fixed)"
AREA_HELD = "the wing's area held as solved (it is free: its own shift is not counted)"


def wing_area_moves(solution: OCPSolution) -> bool:
    """Whether the answer's wing area is a free variable off its bounds (it then moves with any constant)."""
    problem = solution.problem
    if problem is None or "morphology" not in problem.blocks:
        return False
    index = int(problem.indices("morphology")[0])
    lower, upper = np.concatenate(problem.w_lower)[index], np.concatenate(problem.w_upper)[index]
    area = float(solution.result.w[index])
    gap = ACTIVE_GAP * max(1.0, abs(area))
    return bool(lower < upper and area - lower > gap and upper - area > gap)


def specific_power_basis(solution: OCPSolution) -> str:
    """What a specific-power derivative of this answer holds: :data:`EXACT` or :data:`AREA_HELD`."""
    return AREA_HELD if wing_area_moves(solution) else EXACT


def _area_mass_slope(solution: OCPSolution) -> float:
    """d(total mass)/d(wing area) [kg/m^2] at the answer's area (central difference of total_mass)."""
    area, config = float(solution.morphology[0]), solution.mode.model.config
    step = 1e-6 * area
    return float(total_mass(config, area + step) - total_mass(config, area - step)) / (2.0 * step)


GRID_BLOCKS = ("X0", "Xc", "Uc", "I")
"""The collocation grid's variable blocks: their bounds are the states' and controls' ranges at every point
(reported by the solve's violated groups, not here)."""
ACTIVE = 1e-8
"""A bound's multiplier above which (in the objective's unit per the variable's) it may count as active..."""
ACTIVE_GAP = 1e-6
"""... where the variable also lies within this (relative) of it: IPOPT's interior multipliers of inactive
bounds are small but not zero."""


def bound_sensitivities(solution: OCPSolution) -> list[dict[str, Any]]:
    """The active bounds of the problem's global variables (morphology, period, pitch, gear ratios, linkage
    lengths, ...): ``name`` (``block[k] lower|upper bound``), ``value`` (the bound), ``dJ_dbound`` (``-lam_x``,
    CasADi's multiplier: what moving the bound outwards by one unit changes the objective by), and the
    specific power's (exact for the area's own bound, whose area moves with it; else with the area held: see
    the module docstring).  An inactive bound is worth nothing and not listed."""
    problem, result = solution.problem, solution.result
    if problem is None:
        raise ValueError("the solution carries no transcribed problem (it was solved in another process)")
    lower, upper = np.concatenate(problem.w_lower), np.concatenate(problem.w_upper)
    mass, basis = solution.total_mass_kg, specific_power_basis(solution)
    rows = []
    for name in problem.blocks:
        if name in GRID_BLOCKS:
            continue
        for k, index in enumerate(problem.indices(name)):
            multiplier = float(result.lam_x[index])
            side = "upper" if multiplier > 0 else "lower"
            bound = upper[index] if side == "upper" else lower[index]
            at_bound = abs(result.w[index] - bound) <= ACTIVE_GAP * max(1.0, abs(bound))
            if abs(multiplier) <= ACTIVE or not at_bound or lower[index] == upper[index]:
                continue   # inactive, or a fixed value (a setting, not a bound)
            specific, row_basis = -multiplier / mass, basis
            if name == "morphology" and k == 0:   # the area on its bound: it moves with it, and its mass
                specific -= solution.mean_power_W / mass**2 * _area_mass_slope(solution)
                row_basis = "exact (the area moves with its bound)"
            rows.append({"name": f"{name}[{k}] {side} bound", "value": float(bound), "dJ_dbound": -multiplier,
                         "dP_dbound_W_per_kg": specific, "dP_dp_basis": row_basis})
    return rows


MOTOR_LIMITS = ("max_current_A", "max_motor_speed_rad_s", "max_electrical_power_W")
"""The motor ratings a mechanism answer is held to (``motor.toml``): bounds of its rows and variables."""


def limit_sensitivities(solution: OCPSolution) -> list[dict[str, Any]]:
    """With the mechanism in the loop: what one more unit of each motor rating (:data:`MOTOR_LIMITS`) is worth,
    ``-sum_i lam_i d(bound_i)/d(rating)`` over every bound the rating sets (the current and speed rows at and
    between the points, the electrical power's variables and rows), the bounds' derivative taken from the
    problem built again with the rating moved (the bounds are linear in it)."""
    mode, problem, result = solution.mode, solution.problem, solution.result
    if not hasattr(mode, "mechanism") or problem is None:
        return []
    def bounds(of: Any) -> np.ndarray:
        scale = of.constraint_scale()
        lbg, ubg = of.scaled_bounds()
        return np.concatenate([np.concatenate(of.w_lower), np.concatenate(of.w_upper), lbg * scale, ubg * scale])

    base = bounds(problem)
    n_w, n_g = len(result.w), len(result.lam_g)
    lam = np.concatenate([result.lam_x, result.lam_g])
    rows = []
    for rating in MOTOR_LIMITS:
        value = float(getattr(mode.motor, rating))
        step = 1e-6 * value
        moved = copy.copy(mode)
        moved.mechanism = dataclasses.replace(mode.mechanism, motor=dataclasses.replace(mode.motor, **{rating: value + step}))
        moved.motor = moved.mechanism.motor
        with np.errstate(invalid="ignore"):   # an infinite bound stays infinite: it moves by nothing
            slope = np.nan_to_num((bounds(PeriodicFlightOCP.of(moved, solution.beat.transcription).build()[0]) - base)
                                  / step, nan=0.0, posinf=0.0, neginf=0.0)
        lower_slope = np.concatenate([slope[:n_w], slope[2 * n_w:2 * n_w + n_g]])
        upper_slope = np.concatenate([slope[n_w:2 * n_w], slope[2 * n_w + n_g:]])
        derivative = -float(np.sum(lam * np.where(lam < 0, lower_slope, upper_slope)))
        rows.append({"name": f"motor.{rating}", "value": value, "dJ_dp": derivative,
                     "dP_dp_W_per_kg": derivative / solution.total_mass_kg,
                     "dP_dp_basis": specific_power_basis(solution),
                     "elasticity": value * derivative / result.objective if result.objective else float("nan")})
    return rows


def _mass_slope(config: dict[str, Any], parameter: Parameter, wing_area: float) -> float:
    """d(total mass)/d(parameter) by a central difference of :func:`total_mass` (zero where the parameter is
    not in the vehicle's config or does not weigh)."""
    if parameter.section not in config or parameter.key not in config[parameter.section]:
        return 0.0
    value = parameter.value(config)
    step = 1e-6 * max(abs(value), 1e-3)
    masses = [float(total_mass(parameter.moved(config, value + sign * step), wing_area)) for sign in (1.0, -1.0)]
    return (masses[0] - masses[1]) / (2.0 * step)
