"""Steady gliding flight of the rigid, non-flapping vehicle (the wings frozen at their offsets).

Trim: find the speed ``V``, flight-path angle ``gamma`` (velocity above the horizon) and pitch such that the
body accelerations vanish with the joints at rest: ``dihedral = sweep = 0``, shoulder and wrist incidences at
their offsets.  A steady glide is the reference case of the flight model: there every strip of a panel sees
the same angle of attack ``pitch + incidence - gamma``, so the glide angle can be checked by hand from the
section coefficients (``tan(-gamma) = D / L``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robur_opt.models.dynamics import FlightModel
from robur_opt.simulation.aero_states import equilibrium_states


@dataclass(frozen=True)
class GlideTrim:
    """A trimmed glide (SI units, radians)."""

    speed_m_s: float
    flight_path_angle_rad: float
    pitch_rad: float
    joint_angles: np.ndarray
    wing_area_m2: float
    aspect_ratio: float
    residual: float


def trim_glide(
    model: FlightModel, wing_area_m2: float, aspect_ratio: float, shoulder_incidence_rad: float,
    wrist_incidence_rad: float = 0.0, guess: tuple[float, float, float] = (8.0, -0.1, 0.0),
) -> GlideTrim:
    """Solve for the steady glide with the given incidences (the wrist's relative to the inner panel);
    raises ``RuntimeError`` if the trim does not converge."""
    joints = np.array([0.0, shoulder_incidence_rad, 0.0, wrist_incidence_rad])
    morphology = [wing_area_m2, aspect_ratio]

    def accelerations(unknowns: np.ndarray) -> np.ndarray:
        speed, gamma, pitch = unknowns
        q = np.concatenate([[0.0, 0.0, pitch], joints])
        qd = np.concatenate([[speed * math.cos(gamma), speed * math.sin(gamma), 0.0], np.zeros(4)])
        aero_state = equilibrium_states(model, q[:, None], qd[:, None], morphology)   # a steady flow
        return np.asarray(model.dynamics(Q=q, Qdot=qd, joint_acceleration=np.zeros(4), morphology=morphology,
                                          parameters=model.parameter_values, aero_state=aero_state)
                          ["body_acceleration"]).ravel()

    from scipy.optimize import fsolve  # here, not at the top: the module takes most of a second to import

    solution, info, status, message = fsolve(accelerations, np.asarray(guess, float), full_output=True, xtol=1e-13)
    residual = float(np.max(np.abs(info["fvec"])))
    if status != 1 or residual > 1e-8:
        raise RuntimeError(f"glide trim did not converge ({message.strip()}; residual {residual:.3g} m/s^2)")
    return GlideTrim(float(solution[0]), float(solution[1]), float(solution[2]), joints, wing_area_m2,
                     aspect_ratio, residual)
