"""Free flight with free joints: the general periodic minimum-power wingbeat (the default mode).

States ``x = (Q, Qdot)`` with ``Q = (x, z, pitch, dihedral, shoulder_incidence, wrist_sweep,
wrist_incidence)``; point variables ``u = (Qddot, p_plus, p_minus)``: all seven accelerations (the joint ones
are the controls, held constant over each interval; the body ones are fixed by the equations of motion)
and the positive and negative parts of each joint's power.  (Joint accelerations free at every collocation
point let the optimiser cancel the torque at the points where the power is sampled and hide the work in
between; one value per interval closes that gap.)  At every collocation point::

    body rows of the inverse dynamics = 0           the body is free: no force but gravity and air
    p_plus_j - p_minus_j = tau_j qdot_j,  p_plus, p_minus >= 0

Boundary conditions: ``x`` advances by ``V T`` over the beat (mean forward speed = V), every other state is
periodic; ``x(0) = z(0) = 0``; the phase is fixed by ``dihedral_rate(0) = 0`` (t = 0 at the top of the
stroke).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from robur_opt.models.dynamics import N_BODY, N_JOINTS
from robur_opt.ocp.beat import CollocatedBeat
from robur_opt.ocp.collocation import PointModel
from robur_opt.ocp.layout import Layout
from robur_opt.ocp.modes.base import POWER_SCALE_W, FlightMode, assemble_info, point_model_of, select_blocks, stack_rows
from robur_opt.ocp.modes.registry import register_mode
from robur_opt.ocp.structured_nlp import TranscribedProblem


@register_mode("free_joints", "free flight, the four joints general periodic functions (the default)")
class FreeJoints(FlightMode):
    """Free flight, every joint a collocated state driven by its held acceleration (module docstring)."""

    cold_start_mu_strategy = "monotone"
    """From a seed, 28 problems (7-20 m/s, N = 25 and 50): 1,799 iterations and 39.6 s against the adaptive
    strategy's 2,141 and 52.9 s, optima within 0.5 % either way; N = 50 at 10 m/s 65 against 77 iterations
    (docs/ocp.md)."""

    states = Layout([("body", N_BODY), ("joints", N_JOINTS), ("body_rates", N_BODY), ("joint_rates", N_JOINTS)])
    points = Layout([("body_acc", N_BODY), ("joint_acc", N_JOINTS), ("power_plus", N_JOINTS),
                     ("power_minus", N_JOINTS)])

    def joint_state_info(self) -> dict[str, dict[str, Any]]:
        """Bounds and scales of ``joints`` (the config's ranges) and ``joint_rates`` (its rate limit)."""
        rate = self.config["ocp"]["joint_rate_limit_rad_s"]
        return {"joints": {"lower": self.joint_ranges[:, 0], "upper": self.joint_ranges[:, 1], "scale": 1.0},
                "joint_rates": {"lower": -rate, "upper": rate, "scale": self.omega}}

    def state_info(self) -> dict[str, np.ndarray]:
        return assemble_info(self.states, self.body_state_info() | self.joint_state_info() | self.aero_state_info())

    def point_info(self) -> dict[str, np.ndarray]:
        omega = self.omega
        P = self.points
        lower = P.assemble(body_acc=-np.inf, joint_acc=-np.inf, power_plus=0.0, power_minus=0.0)
        upper = np.full(P.size, np.inf)
        if not self.settings.folding:
            lower[P.index("joint_acc", 2)] = upper[P.index("joint_acc", 2)] = 0.0   # the wrist sweep's
        scale = P.assemble(body_acc=[omega, omega, omega**2 * 0.1], joint_acc=omega**2, power_plus=POWER_SCALE_W,
                           power_minus=POWER_SCALE_W)
        return {"lower": lower, "upper": upper, "scale": scale}

    def state_guess(self, s: np.ndarray) -> np.ndarray:
        Q, Qd, _ = self.seed_coordinates(s)
        return self.states.assemble(body=Q[:, :N_BODY], joints=Q[:, N_BODY:], body_rates=Qd[:, :N_BODY],
                                    joint_rates=Qd[:, N_BODY:], **self.aero_state_guess(Q, Qd))

    def point_guess(self, s: np.ndarray) -> np.ndarray:
        _, _, Qdd = self.seed_coordinates(s)
        plus, minus = self.seed_power_split(s)
        return self.points.assemble(body_acc=Qdd[:, :N_BODY], joint_acc=Qdd[:, N_BODY:], power_plus=plus,
                                    power_minus=minus)

    def point_model(self, parameters: Layout) -> PointModel:
        S, U = self.states, self.points
        x, u, t, P = ca.SX.sym("x", S.size), ca.SX.sym("u", U.size), ca.SX.sym("t"), ca.SX.sym("P", parameters.size)
        K = self.constant_symbols()
        Q, Qd = ca.vertcat(x[S["body"]], x[S["joints"]]), ca.vertcat(x[S["body_rates"]], x[S["joint_rates"]])
        Qdd = ca.vertcat(u[U["body_acc"]], u[U["joint_acc"]])
        reaction, tau, aero_rate = self.model.body_reaction_and_torque(Q, Qd, Qdd, P[parameters["morphology"]], K,
                                                                       self.aero_symbols(x))
        p_plus, p_minus = u[U["power_plus"]], u[U["power_minus"]]
        path = stack_rows({
            "body reaction": (reaction, 0.0, 0.0, self.reaction_scale),
            "power split": (p_plus - p_minus - tau * x[S["joint_rates"]], 0.0, 0.0, POWER_SCALE_W)})
        integrands = ca.vertcat(2.0 * ca.sum1(ca.vertcat(p_plus, p_minus)), self.rho * ca.sumsqr(u[U["joint_acc"]]))
        function = ca.Function("flight_point", [x, u, t, P, K], [ca.vertcat(Qd, Qdd, aero_rate), path.expression,
                                                                 integrands])
        return point_model_of(function, path, constants=self.constants)

    def held_controls(self) -> np.ndarray:
        return self.points.indices("joint_acc")

    def boundary_constraints(self, problem: TranscribedProblem, X0: Any, means: Any, scale: np.ndarray) -> None:
        rate = self.states.index("joint_rates", 0)   # the dihedral rate
        problem.constrain("phase", X0[rate], 0.0, 0.0, scale[rate])
        self.pin_start_position(problem, X0)

    def coordinates(self, beat: CollocatedBeat, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, xdot = beat.states(s), beat.state_rates(s)
        S = self.states
        return (x[:, S.indices("body", "joints")], x[:, S.indices("body_rates", "joint_rates")],
                xdot[:, S.indices("body_rates", "joint_rates")])


class FreeJointsSubset(FlightMode):
    """A mode whose states and point variables are some of :class:`FreeJoints`' blocks, with the same bounds
    and scales (the wind tunnel's joints without the body, the sinusoid's body without the joints)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._free = FreeJoints(self.model, self.settings, self.seed)

    def state_info(self) -> dict[str, np.ndarray]:
        return select_blocks(self._free.state_info(), self._free.states, self.states.names)

    def point_info(self) -> dict[str, np.ndarray]:
        return select_blocks(self._free.point_info(), self._free.points, self.points.names)
