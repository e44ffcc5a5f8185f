"""The wind tunnel: the body held at speed V and a pitch (given, or free as a trim variable).

States are the joints only (angles and rates); point variables the joint accelerations (held per interval)
and each joint's power split.  The cycle-mean body reaction (the force and moment the sting would supply
besides weight) must vanish: mean lift = weight, mean thrust = drag, mean pitching moment = 0.  Verification
re-evaluates those means and the power by a fine trapezoidal rule (the body does not move).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from robur_opt.models.dynamics import N_BODY, N_JOINTS
from robur_opt.ocp.beat import CollocatedBeat
from robur_opt.ocp.collocation import PointModel
from robur_opt.ocp.layout import Layout
from robur_opt.ocp.modes.base import POWER_SCALE_W, GlobalVariable, point_model_of, stack_rows
from robur_opt.ocp.modes.free_joints import FreeJointsSubset
from robur_opt.ocp.modes.registry import register_mode
from robur_opt.ocp.structured_nlp import TranscribedProblem


@register_mode("wind_tunnel", "the body held at the speed and pitch; cycle-mean lift = weight, thrust = drag",
               chooses=lambda settings: settings.wind_tunnel)
class WindTunnel(FreeJointsSubset):
    """The joints' periodic motion on a held body, trimmed by the cycle-mean reaction (module docstring)."""

    record_mode = "wind_tunnel"
    body_is_free = False
    n_integrands = 5   # power, regularisation, the body reaction's three components
    states = Layout([("joints", N_JOINTS), ("joint_rates", N_JOINTS)])
    points = Layout([("joint_acc", N_JOINTS), ("power_plus", N_JOINTS), ("power_minus", N_JOINTS)])

    def state_guess(self, s: np.ndarray) -> np.ndarray:
        q, qd, _ = self.seed_motion(s)
        return self.states.assemble(joints=q, joint_rates=qd, **self.aero_state_guess(*self.held_body(q, qd)))

    def held_body(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The flight model's Q, Qdot (n x 7) of joints ``q, qd`` on the body held at the speed and the
        seed's pitch (the guess's)."""
        n, pitch = len(q), np.clip(self.seed.pitch_rad, *self.pitch_bounds())
        return (np.column_stack([np.zeros((n, 2)), np.full(n, pitch), q]),
                np.column_stack([np.full(n, self.settings.speed_m_s), np.zeros((n, 2)), qd]))

    def point_guess(self, s: np.ndarray) -> np.ndarray:
        _, _, qdd = self.seed_motion(s)
        plus, minus = self.seed_power_split(s)
        return self.points.assemble(joint_acc=qdd, power_plus=plus, power_minus=minus)

    def pitch_bounds(self) -> tuple[float, float]:
        if self.settings.pitch_rad is None:
            low, high = self.config["ocp"]["pitch_range_rad"]
            return low, high
        return super().pitch_bounds()

    def parameters(self) -> dict[str, GlobalVariable]:
        """The speed, fixed by its bounds (a parameter, not a constant of the point model: one compiled
        library serves every speed; IPOPT removes fixed variables)."""
        v = self.settings.speed_m_s
        return {"speed": (v, v, np.array([v]), 10.0)}

    def point_model(self, parameters: Layout) -> PointModel:
        S, U = self.states, self.points
        x, u, t, P = ca.SX.sym("x", S.size), ca.SX.sym("u", U.size), ca.SX.sym("t"), ca.SX.sym("P", parameters.size)
        K = self.constant_symbols()
        pitch, speed = P[parameters.index("pitch")], P[parameters.index("speed")]
        Q = ca.vertcat(0.0, 0.0, pitch, x[S["joints"]])
        Qd = ca.vertcat(speed, 0.0, 0.0, x[S["joint_rates"]])
        Qdd = ca.vertcat(0.0, 0.0, 0.0, u[U["joint_acc"]])
        reaction, tau, aero_rate = self.model.body_reaction_and_torque(Q, Qd, Qdd, P[parameters["morphology"]], K,
                                                                       self.aero_symbols(x))
        p_plus, p_minus = u[U["power_plus"]], u[U["power_minus"]]
        path = stack_rows({
            "power split": (p_plus - p_minus - tau * x[S["joint_rates"]], 0.0, 0.0, POWER_SCALE_W)})
        integrands = ca.vertcat(2.0 * ca.sum1(ca.vertcat(p_plus, p_minus)), self.rho * ca.sumsqr(u[U["joint_acc"]]),
                                reaction)
        function = ca.Function("flight_point", [x, u, t, P, K], [ca.vertcat(x[S["joint_rates"]], u[U["joint_acc"]],
                                                                           aero_rate),
                                                              path.expression, integrands])
        return point_model_of(function, path, constants=self.constants)

    def held_controls(self) -> np.ndarray:
        return self.points.indices("joint_acc")

    def integral_scale(self) -> np.ndarray:
        return np.concatenate([super().integral_scale(), self.reaction_scale])

    def boundary_constraints(self, problem: TranscribedProblem, X0: Any, means: Any, scale: np.ndarray) -> None:
        rate = self.states.index("joint_rates", 0)   # the dihedral rate
        problem.constrain("phase", X0[rate], 0.0, 0.0, scale[rate])
        problem.constrain("cycle-mean balance (lift = weight, thrust = drag, moment = 0)", means[2:5], 0.0, 0.0,
                          self.reaction_scale)

    def coordinates(self, beat: CollocatedBeat, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, xdot = beat.states(s), beat.state_rates(s)
        S, n, speed = self.states, len(s), self.settings.speed_m_s
        Q = np.column_stack([speed * beat.period_s * s, np.zeros(n), np.full(n, beat.pitch_rad), x[:, S["joints"]]])
        Qd = np.column_stack([np.full(n, speed), np.zeros((n, 2)), x[:, S["joint_rates"]]])
        Qdd = np.column_stack([np.zeros((n, N_BODY)), xdot[:, S["joint_rates"]]])
        return Q, Qd, Qdd
