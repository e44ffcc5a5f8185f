"""The aerodynamic model's states along a prescribed motion (the simulated wind tunnel's, a glide's): where
they rest in a steady flow, and their periodic response to a periodic one, integrated over periods from there."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from robur_opt.models.dynamics import FlightModel
from robur_opt.models.wingbeat import joint_motion

SETTLE_PERIODS = 4
"""Periods integrated from the equilibrium, the last kept (a lag of ``tau`` settles as ``exp(-T / tau)`` a
period: by 1e-20 after three at tau = T / 15)."""


def equilibrium_states(model: FlightModel, Q: np.ndarray, Qd: np.ndarray, morphology: Any) -> np.ndarray:
    """The states' equilibrium in the flow of each column of ``Q, Qd`` (7 x n): (states x n)."""
    out = model.aero_equilibrium.map(Q.shape[1])(Q=Q, Qdot=Qd, morphology=morphology,
                                                  parameters=model.parameter_values)
    return np.asarray(out["aero_state"])


def periodic_states(model: FlightModel, genes: np.ndarray, speed: float, pitch: float, t: np.ndarray) -> np.ndarray:
    """The states' periodic response at the times ``t`` (within one period from 0) of the sinusoidal wingbeat
    ``genes`` on a body held at ``speed`` and ``pitch``: integrated by CVODES (BDF: a short lag is stiff)
    over :data:`SETTLE_PERIODS` periods from the equilibrium, the last kept.  (states x n)."""
    if not model.n_aero_states:
        return np.zeros((0, len(t)))
    time, state = ca.SX.sym("t"), ca.SX.sym("aero_state", model.n_aero_states)
    q, qd, qdd = joint_motion(time, ca.DM(genes))
    Q, Qd = ca.vertcat(speed * time, 0.0, pitch, q), ca.vertcat(speed, 0.0, 0.0, qd)
    rate = model.inverse_dynamics(Q=Q, Qdot=Qd, Qddot=ca.vertcat(0.0, 0.0, 0.0, qdd), morphology=genes[0:2],
                                  parameters=model.parameter_values, aero_state=state)["aero_state_rate"]
    period = 1.0 / genes[2]
    last = (SETTLE_PERIODS - 1) * period
    grid = np.concatenate([[0.0], last + np.asarray(t, float)])
    integrator = ca.integrator("aero_states", "cvodes", {"x": state, "t": time, "ode": rate}, 0.0, grid[1:],
                               {"abstol": 1e-10, "reltol": 1e-8})
    start = equilibrium_states(model, np.asarray(ca.DM(ca.Function("q0", [time], [Q])(0.0))),
                               np.asarray(ca.DM(ca.Function("qd0", [time], [Qd])(0.0))), genes[0:2])[:, 0]
    return np.asarray(integrator(x0=start)["xf"])
