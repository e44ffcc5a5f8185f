"""Free flight with sinusoidal joints: the best sinusoid under exactly the free-joint problem's constraints.

The joints are the analytic sinusoids of :mod:`robur_opt.models.wingbeat` with free genes (frequency = 1/T);
the states are the body's only, the point variables its accelerations and each joint's power split.  The
variables are the genes in harmonic form (:data:`robur_opt.models.wingbeat.HARMONIC_NAMES`: each incidence
``c sin + s cos``, its amplitude bound ``hypot(c, s) <= A_max`` a path constraint), because at zero amplitude
the phase of the amplitude-and-phase form has no gradient and IPOPT stays on that corner.  The sinusoid's
phase is its own: no phase condition.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from robur_opt.models.dynamics import N_BODY, N_JOINTS
from robur_opt.models.wingbeat import (
    SHOULDER_INCIDENCE_HARMONIC,
    WRIST_INCIDENCE_HARMONIC,
    genes_from_harmonic,
    harmonic_bounds,
    harmonic_from_genes,
    harmonic_motion,
    sample_joint_motion,
    stroke_top_time,
)
from robur_opt.ocp.beat import CollocatedBeat
from robur_opt.ocp.collocation import PointModel
from robur_opt.ocp.layout import Layout
from robur_opt.ocp.modes.base import POWER_SCALE_W, GlobalVariable, point_model_of, stack_rows
from robur_opt.ocp.modes.free_joints import FreeJointsSubset
from robur_opt.ocp.modes.registry import register_mode
from robur_opt.ocp.structured_nlp import TranscribedProblem

HARMONIC_GENES = "sinusoid_genes"   # the parameter block of the genes in harmonic form (9 values)


@register_mode("sinusoidal_joints", "free flight, the joints the 12-gene sinusoids with free genes",
               chooses=lambda settings: settings.sinusoidal_joints)
class SinusoidalJoints(FreeJointsSubset):
    """Free flight, the joints analytic sinusoids of free genes (module docstring)."""

    joints_are_states = False
    states = Layout([("body", N_BODY), ("body_rates", N_BODY)])
    points = Layout([("body_acc", N_BODY), ("power_plus", N_JOINTS), ("power_minus", N_JOINTS)])

    def state_guess(self, s: np.ndarray) -> np.ndarray:
        return self._free.state_guess(s)[:, self._free.states.indices(*self.states.names)]

    def point_guess(self, s: np.ndarray) -> np.ndarray:
        return self._free.point_guess(s)[:, self._free.points.indices(*self.points.names)]

    def parameters(self) -> dict[str, GlobalVariable]:
        genes = np.clip(self.seed.genes, self.gene_lower, self.gene_upper)
        if not self.settings.folding:
            genes[[5, 10]] = 0.0
        lower, upper, _ = harmonic_bounds(self.gene_lower, self.gene_upper, self.settings.folding)
        guess = harmonic_from_genes(genes)
        return {HARMONIC_GENES: (lower, upper, guess, np.maximum(np.abs(guess), 0.1))}

    def point_model(self, parameters: Layout) -> PointModel:
        S, U = self.states, self.points
        x, u, t, P = ca.SX.sym("x", S.size), ca.SX.sym("u", U.size), ca.SX.sym("t"), ca.SX.sym("P", parameters.size)
        K = self.constant_symbols()
        period, harmonic = P[parameters.index("T")], P[parameters[HARMONIC_GENES]]
        q_j, qd_j, qdd_j = harmonic_motion(t + stroke_top_time(period), 1.0 / period, harmonic)
        Q, Qd = ca.vertcat(x[S["body"]], q_j), ca.vertcat(x[S["body_rates"]], qd_j)
        Qdd = ca.vertcat(u[U["body_acc"]], qdd_j)
        reaction, tau, aero_rate = self.model.body_reaction_and_torque(Q, Qd, Qdd, P[parameters["morphology"]], K,
                                                                       self.aero_symbols(x))
        p_plus, p_minus = u[U["power_plus"]], u[U["power_minus"]]
        # each incidence's amplitude hypot(c, s) within its gene bound (global constraints must be linear, so
        # it is a path constraint: the same at every point); the box alone would allow sqrt(2) times it
        radius = harmonic_bounds(self.gene_lower, self.gene_upper)[2]
        amplitude = ca.vertcat(ca.sumsqr(harmonic[SHOULDER_INCIDENCE_HARMONIC]),
                               ca.sumsqr(harmonic[WRIST_INCIDENCE_HARMONIC])) - radius**2
        path = stack_rows({
            "body reaction": (reaction, 0.0, 0.0, self.reaction_scale),
            "power split": (p_plus - p_minus - tau * qd_j, 0.0, 0.0, POWER_SCALE_W),
            "incidence amplitudes": (amplitude, -np.inf, 0.0, radius**2)})
        integrands = ca.vertcat(2.0 * ca.sum1(ca.vertcat(p_plus, p_minus)), self.rho * ca.sumsqr(qdd_j))
        function = ca.Function("flight_point", [x, u, t, P, K], [ca.vertcat(x[S["body_rates"]], u[U["body_acc"]],
                                                                           aero_rate),
                                                              path.expression, integrands])
        return point_model_of(function, path, constants=self.constants)

    def boundary_constraints(self, problem: TranscribedProblem, X0: Any, means: Any, scale: np.ndarray) -> None:
        self.pin_start_position(problem, X0)

    def decoded_design(self, values: dict[str, np.ndarray], morphology: np.ndarray, period_s: float
                       ) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
        return values, genes_from_harmonic(morphology, 1.0 / period_s, values[HARMONIC_GENES])

    def coordinates(self, beat: CollocatedBeat, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, xdot = beat.states(s), beat.state_rates(s)
        S = self.states
        q, qd, qdd = sample_joint_motion(s * beat.period_s + stroke_top_time(beat.period_s), beat.sinusoid_genes)
        return (np.hstack([x[:, S["body"]], q.T]), np.hstack([x[:, S["body_rates"]], qd.T]),
                np.hstack([xdot[:, S["body_rates"]], qdd.T]))
