"""Mechanical power of the joints: no elastic storage, so negative work costs as much as positive.

For one wing with joint torques ``tau`` and rates ``qdot`` (both wings move alike, hence the factor 2)::

    P_abs      = 2 sum_j |tau_j qdot_j|          the cost the GA and the OCP minimise
    P_aero     = 2 sum_j |tau_aero_j qdot_j|     the aerodynamic part of the torques alone
    P_positive = 2 sum_j max(tau_j qdot_j, 0)    positive work only (what an ideal elastic store would cost)
"""

from __future__ import annotations

import functools
from typing import Any

import casadi as ca
import numpy as np


def power_expressions(tau: Any, tau_aero: Any, qdot: Any) -> tuple[Any, Any, Any]:
    """``(P_abs, P_aero, P_positive)`` [W] for both wings from one wing's torques and rates (CasADi)."""
    joint_power = tau * qdot
    p_abs = 2.0 * ca.sum1(ca.fabs(joint_power))
    p_aero = 2.0 * ca.sum1(ca.fabs(tau_aero * qdot))
    p_positive = 2.0 * ca.sum1(ca.fmax(joint_power, 0.0))
    return p_abs, p_aero, p_positive


@functools.lru_cache(maxsize=1)
def power_function() -> ca.Function:
    """CasADi Function ``(tau[4], tau_aero[4], qdot[4]) -> (P_abs, P_aero, P_positive)``."""
    tau, tau_aero, qdot = ca.SX.sym("tau", 4), ca.SX.sym("tau_aero", 4), ca.SX.sym("qdot", 4)
    return ca.Function("joint_power", [tau, tau_aero, qdot], list(power_expressions(tau, tau_aero, qdot)),
                       ["tau", "tau_aero", "qdot"], ["abs", "aero", "positive"])


def power_series(tau: np.ndarray, tau_aero: np.ndarray, qdot: np.ndarray) -> dict[str, np.ndarray]:
    """Instantaneous powers [W] for samples stacked as rows (n x 4 arrays)."""
    out = power_function()(np.asarray(tau).T, np.asarray(tau_aero).T, np.asarray(qdot).T)
    return {name: np.asarray(value).ravel() for name, value in zip(("abs", "aero", "positive"), out)}
