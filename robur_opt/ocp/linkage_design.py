"""The linkage lengths as design variables of the mechanism-in-the-loop OCP (``--free-linkage``).

Each mechanism's lever ``a``, crank ``b`` and rod ``L`` within ``MechanismSettings.linkage_bounds``, in the
parameter vector after the gear ratios (:data:`robur_opt.models.drive_model.LINKAGE_LENGTHS` order).  The
rod condition ``L >= ROD_MARGIN sqrt(2) b`` is a linear global constraint; the closure, singularity and
lever-reach conditions are path rows of the mode (docs/linkage.md derives each).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from robur_opt.models.linkage import ROD_CONDITION_FACTOR
from robur_opt.ocp.mechanism_settings import LINKAGE_KEYS, MechanismSettings
from robur_opt.ocp.structured_nlp import TranscribedProblem

ROD_MARGIN = 1.01
"""The rod condition is held 1 % inside ``L > sqrt(2) b`` (the design rule is strict, and IPOPT may end a
hair outside a bound)."""
MECHANISMS = ("front", "rear")


def linkage_bounds(mechanism: MechanismSettings) -> np.ndarray:
    """(6, 2) lower and upper bounds [m] in :attr:`WingDrive.lengths` order."""
    bounds = mechanism.linkage_bounds or {}
    return np.array([bounds[name][key] for name in MECHANISMS for key in LINKAGE_KEYS], float)


def linkage_guess(mechanism: MechanismSettings) -> np.ndarray:
    """The drive's lengths, clipped into the bounds when they are free."""
    lengths = mechanism.drive.lengths
    if not mechanism.free_linkage:
        return lengths
    bounds = linkage_bounds(mechanism)
    return np.clip(lengths, bounds[:, 0], bounds[:, 1])


def linkage_variable(mechanism: MechanismSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(lower, upper, guess, scale)`` of the lengths block (scaled by the drive's own lengths)."""
    bounds = linkage_bounds(mechanism)
    return bounds[:, 0], bounds[:, 1], linkage_guess(mechanism), mechanism.drive.lengths


def constrain_rod_condition(problem: TranscribedProblem, lengths: Any) -> None:
    """``L - ROD_MARGIN sqrt(2) b >= 0`` for both mechanisms (linear in the lengths)."""
    factor = ROD_MARGIN * ROD_CONDITION_FACTOR
    problem.constrain("rod condition L > sqrt(2) b", ca.vertcat(lengths[2] - factor * lengths[1],
                                                                lengths[5] - factor * lengths[4]),
                      0.0, np.inf, 0.01)


def rod_condition_binding(lengths: Any) -> list[str]:
    """The mechanisms whose chosen lengths hold the rod condition at its margin (within 0.1 %)."""
    values = np.asarray(lengths, float)
    return [f"{name} rod condition L > sqrt(2) b" for k, name in enumerate(MECHANISMS)
            if values[3 * k + 2] <= ROD_MARGIN * ROD_CONDITION_FACTOR * values[3 * k + 1] * (1 + 1e-3)]
