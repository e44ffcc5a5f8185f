"""Is a periodic answer's flight stable?  Open-loop Floquet analysis: the joints move as solved, the body
(and the aerodynamic model's states) answers, and the monodromy matrix ``M = d y(T) / d y(0)`` of the state
``y = (x, z, pitch, xdot, zdot, pitchdot, aerodynamic states...)`` over one period says how a small
disturbance grows or dies away from one wingbeat to the next: by each eigenvalue (Floquet multiplier) ``mu``
along its eigenvector.

``x`` and ``z`` are cyclic (the air is uniform, gravity constant): a shifted start gives the same flight
shifted, so their columns of ``M`` are unit vectors and two multipliers are exactly 1; they say nothing
about stability and are reported apart.  The flight is stable when every other multiplier lies inside the
unit circle (``spectral_radius < 1 - NEUTRAL``).  ``M`` is taken by central differences of re-simulated
periods (:class:`robur_opt.ocp.resimulation.BodyResimulation`, DOP853 at 1e-9), two per state.  A
computation that fails is reported as failed (``computed: False``), never as stable.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robur_opt.ocp.resimulation import BodyResimulation, ResimulationFailed
from robur_opt.ocp.solution import OCPSolution

BODY_STATES = ("x", "z", "pitch", "xdot", "zdot", "pitchdot")
CYCLIC = ("x", "z")
NEUTRAL = 1e-6
"""A multiplier within this of the unit circle is neutral, not stable (the differences' own error is about
1e-8): a flight is called stable when its spectral radius is below ``1 - NEUTRAL``."""
STEP = 1e-5
"""The central differences' step: in metres, radians, m/s, rad/s and the aerodynamic states' own units
(integrated at 1e-9, the derivative comes to about 1e-8 relative)."""


def state_names(solution: OCPSolution) -> tuple[str, ...]:
    return BODY_STATES + tuple(solution.mode.model.aero_state_names)


def monodromy(solution: OCPSolution, step: float = STEP) -> tuple[np.ndarray, np.ndarray]:
    """``(M, y0)``: the monodromy matrix over one period and the start state it is taken at."""
    body = BodyResimulation(solution)
    y0 = body.start_state()
    matrix = np.zeros((len(y0), len(y0)))
    for j in range(len(y0)):
        plus, minus = y0.copy(), y0.copy()
        plus[j] += step
        minus[j] -= step
        matrix[:, j] = (body.period_map(plus) - body.period_map(minus)) / (2.0 * step)
    return matrix, y0


def floquet_stability(solution: OCPSolution, step: float = STEP) -> dict[str, Any]:
    """The ``stability`` record of a periodic answer (module docstring): its multipliers (modulus, and the
    states each mode moves), the spectral radius without the cyclic ones, and whether it is stable."""
    base = {"kind": "open loop (the joints as solved)", "method": "monodromy by central differences of "
            "re-simulated periods (DOP853, rtol 1e-9)", "computed": False}
    if not solution.mode.body_is_free:
        return {**base, "reason": "the body is held (wind tunnel): there is no free flight to be stable"}
    try:
        matrix, _ = monodromy(solution, step)
    except (ResimulationFailed, np.linalg.LinAlgError, ValueError) as error:
        return {**base, "reason": f"the re-simulation failed: {error}"}
    if not np.all(np.isfinite(matrix)):
        return {**base, "reason": "the monodromy matrix is not finite"}
    names = state_names(solution)
    modes, radius, column_error = floquet_modes(matrix, names, CYCLIC)
    return {**base, "computed": True, "states": list(names), "monodromy": matrix.tolist(),
            "cyclic_column_error": column_error, "multipliers": modes, "spectral_radius": radius,
            "stable": bool(radius < 1.0 - NEUTRAL), "period_s": solution.period_s,
            "growth_rate_per_s": float(np.log(radius) / solution.period_s) if radius > 0 else None}


def floquet_modes(matrix: np.ndarray, names: tuple[str, ...], cyclic_names: tuple[str, ...]
                  ) -> tuple[list[dict[str, Any]], float, float]:
    """The modes of a one-beat map ``matrix`` whose ``cyclic_names`` columns are unit vectors: their
    multipliers (1) apart, then every other with the states it moves (eigenvector entries above a tenth of
    its largest); the spectral radius without the cyclic ones; and how far the cyclic columns are from unit
    vectors."""
    cyclic = [names.index(name) for name in cyclic_names]
    rest = [k for k in range(len(names)) if k not in cyclic]
    # block form: the cyclic states' columns are unit vectors, so the multipliers are theirs (1) and those of
    # the other states' block A; an eigenvector v of A extends to the cyclic states as B v / (mu - 1)
    column_error = float(np.max(np.abs(matrix[:, cyclic] - np.eye(len(names))[:, cyclic]))) if cyclic else 0.0
    A, B = matrix[np.ix_(rest, rest)], matrix[np.ix_(cyclic, rest)]
    multipliers, vectors = np.linalg.eig(A)
    modes = [{"multiplier": [float(matrix[k, k]), 0.0], "modulus": float(abs(matrix[k, k])), "cyclic": True,
              "moves": [names[k]], "shape": {n: float(n == names[k]) for n in names}} for k in cyclic]
    for k in np.argsort(-np.abs(multipliers)):
        full = np.zeros(len(names), complex)
        full[rest] = vectors[:, k]
        full[cyclic] = B @ vectors[:, k] / (multipliers[k] - 1.0) if abs(multipliers[k] - 1.0) > 1e-9 else 0.0
        weights = np.abs(full) / max(np.max(np.abs(full[rest])), 1e-300)
        moves = [names[i] for i in np.argsort(-weights) if weights[i] > 0.1 and i in rest]
        modes.append({"multiplier": [float(multipliers[k].real), float(multipliers[k].imag)],
                      "modulus": float(abs(multipliers[k])), "cyclic": False, "moves": moves,
                      "shape": {n: float(w) for n, w in zip(names, weights)}})
    radius = float(np.max(np.abs(multipliers))) if len(multipliers) else 0.0
    return modes, radius, column_error
