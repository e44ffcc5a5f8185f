"""The periodic minimum-power wingbeat: one beat of free period T, transcribed by the given collocation.

Free flight (default).  States ``x = (Q, Qdot)`` with ``Q = (x, z, pitch, dihedral, shoulder_incidence,
wrist_sweep, wrist_incidence)``; point variables ``u = (Qddot, p_plus, p_minus)``: all seven accelerations
(the joint ones are the controls, piecewise constant over each interval; the body ones are fixed by the
equations of motion) and the positive and negative parts of each joint's power.  (Joint accelerations free
at every collocation point let the optimiser cancel the torque at the points where the power is sampled
and hide the work in between; one value per interval closes that gap.)  At every collocation point::

    body rows of the inverse dynamics = 0           the body is free: no force but gravity and air
    p_plus_j - p_minus_j = tau_j qdot_j,  p_plus, p_minus >= 0

Boundary conditions: every state periodic except ``x``, which advances by ``V T`` (mean forward speed = V);
``x(0) = z(0) = 0``; phase fixed by ``dihedral_rate(0) = 0`` (t = 0 at the top of the stroke).  Objective:
``mean(2 sum_j (p_plus_j + p_minus_j))`` = ``mean(2 sum_j |tau_j qdot_j|)`` exactly at the optimum, plus
``rho mean(sum_j qddot_j^2)`` (config ``ocp.acceleration_regularisation_W_s4``, reported separately).

Wind-tunnel mode.  The body is held at speed V and pitch (given, or free as a trim variable); states are
the joints only, and the cycle-mean body reaction (force and moment the sting would supply besides weight)
must vanish: mean lift = weight, mean thrust = drag, mean pitching moment = 0.

Options: morphology (S, AR) fixed from the seed or free within the genome bounds; folding off pins the
sweep to zero; ``sinusoidal_joints`` (free flight) makes the joints the analytic sinusoids of
:mod:`robur_opt.models.wingbeat` with free genes (frequency = 1/T), the states being the body's only: the
best sinusoid under exactly the same constraints, against which the general optimum is compared.  Its
variables are the genes in harmonic form (:data:`robur_opt.models.wingbeat.HARMONIC_NAMES`: each incidence
``c sin + s cos``, its amplitude bound ``hypot(c, s) <= A_max`` a path constraint), because at zero amplitude
the phase of the amplitude-and-phase form has no gradient and IPOPT stays on that corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.config_schema import OCP_SPEED_RANGE_M_S
from robur_opt.errors import UserInputError
from robur_opt.models.dynamics import N_BODY, N_COORDINATES, N_JOINTS, FlightModel, body_reaction_scale
from robur_opt.models.power import power_series
from robur_opt.models.wingbeat import (
    SHOULDER_INCIDENCE_HARMONIC,
    WRIST_INCIDENCE_HARMONIC,
    gene_bounds,
    harmonic_bounds,
    harmonic_from_genes,
    harmonic_motion,
    sample_joint_motion,
    stroke_top_time,
)
from robur_opt.ocp.collocation import Collocation, PointModel, transcribe
from robur_opt.ocp.structured_nlp import TranscribedProblem

JOINT_RANGE_KEYS = ("dihedral_range_rad", "shoulder_incidence_range_rad", "wrist_sweep_range_rad",
                    "wrist_incidence_range_rad")


@dataclass(frozen=True)
class Seed:
    """Initial guess: a sinusoidal wingbeat (12 genes), the body pitch to start from, and where it came from."""

    genes: np.ndarray
    pitch_rad: float = 0.0
    source: str = "sinusoid"
    specific_power_W_per_kg: float = float("nan")
    speed_m_s: float | None = None     # the speed it was found for (a GA run's), if known
    folding: bool | None = None        # whether that search allowed folding, if known


@dataclass(frozen=True)
class FlightOCPSettings:
    """What to solve: speed, mode and options (see the module docstring)."""

    speed_m_s: float
    wind_tunnel: bool = False
    folding: bool = True
    free_morphology: bool = False
    pitch_rad: float | None = None
    sinusoidal_joints: bool = False

    def __post_init__(self) -> None:
        low, high = OCP_SPEED_RANGE_M_S
        if not low <= self.speed_m_s <= high:
            raise UserInputError(f"speed_m_s={self.speed_m_s} must lie in [{low:g}, {high:g}] m/s")
        if self.sinusoidal_joints and self.wind_tunnel:
            raise UserInputError("sinusoidal_joints is a free-flight option (the wind tunnel has no body states)")


class PeriodicFlightOCP:
    """Builds the NLP of one periodic wingbeat and decodes its solution."""

    def __init__(self, model: FlightModel, settings: FlightOCPSettings, transcription: Collocation, seed: Seed) -> None:
        self.model = model
        self.settings = settings
        self.transcription = transcription
        self.seed = seed
        self.config = model.config
        ocp = self.config["ocp"]
        f_low, f_high = ocp["frequency_range_Hz"]
        self.period_bounds = (1.0 / f_high, 1.0 / f_low)
        self.joint_ranges = np.array([ocp[k] for k in JOINT_RANGE_KEYS], dtype=float)
        if not settings.folding:
            self.joint_ranges[2] = [0.0, 0.0]
        self.gene_lower, self.gene_upper = gene_bounds(self.config)
        self.rho = ocp["acceleration_regularisation_W_s4"]

    # -- sizes and scales ------------------------------------------------------------------------
    @property
    def free_flight(self) -> bool:
        return not self.settings.wind_tunnel

    @property
    def sinusoidal(self) -> bool:
        return self.settings.sinusoidal_joints

    def sizes(self) -> tuple[int, int, int]:
        """Numbers of states, point variables and integrands."""
        if self.sinusoidal:
            return 2 * N_BODY, N_BODY + 8, 2
        n_acc = N_COORDINATES if self.free_flight else N_JOINTS
        return 2 * n_acc, n_acc + 8, 2 if self.free_flight else 5

    BODY_STATES = np.array([0, 1, 2, N_COORDINATES, N_COORDINATES + 1, N_COORDINATES + 2])
    BODY_POINTS = np.concatenate([np.arange(N_BODY), np.arange(N_COORDINATES, N_COORDINATES + 8)])

    def _state_info(self) -> dict[str, np.ndarray]:
        info = self._full_state_info()
        return {k: v[self.BODY_STATES] for k, v in info.items()} if self.sinusoidal else info

    def _point_info(self) -> dict[str, np.ndarray]:
        info = self._full_point_info()
        return {k: v[self.BODY_POINTS] for k, v in info.items()} if self.sinusoidal else info

    def _state_guess(self, s: np.ndarray) -> np.ndarray:
        guess = self._full_state_guess(s)
        return guess[:, self.BODY_STATES] if self.sinusoidal else guess

    def _point_guess(self, s: np.ndarray) -> np.ndarray:
        guess = self._full_point_guess(s)
        return guess[:, self.BODY_POINTS] if self.sinusoidal else guess

    def _full_state_info(self) -> dict[str, np.ndarray]:
        ocp = self.config["ocp"]
        rate = ocp["joint_rate_limit_rad_s"]
        omega = 2.0 * math.pi * self.seed.genes[2]
        v = self.settings.speed_m_s
        joint_lower, joint_upper = self.joint_ranges[:, 0], self.joint_ranges[:, 1]
        if self.free_flight:
            lower = np.concatenate([[-np.inf, -np.inf, ocp["pitch_range_rad"][0]], joint_lower,
                                    [0.0, -np.inf, -np.inf], -rate * np.ones(4)])
            upper = np.concatenate([[np.inf, np.inf, ocp["pitch_range_rad"][1]], joint_upper,
                                    [4.0 * v, np.inf, np.inf], rate * np.ones(4)])
            scale = np.concatenate([[v / self.seed.genes[2], 0.1, 0.1], np.ones(4), [v, 1.0, 1.0], omega * np.ones(4)])
        else:
            lower = np.concatenate([joint_lower, -rate * np.ones(4)])
            upper = np.concatenate([joint_upper, rate * np.ones(4)])
            scale = np.concatenate([np.ones(4), omega * np.ones(4)])
        return {"lower": lower, "upper": upper, "scale": scale}

    def _full_point_info(self) -> dict[str, np.ndarray]:
        omega = 2.0 * math.pi * self.seed.genes[2]
        n_acc = N_COORDINATES if self.free_flight else N_JOINTS
        acc_scale = np.concatenate([[omega, omega, omega**2 * 0.1], omega**2 * np.ones(4)]) if self.free_flight \
            else omega**2 * np.ones(4)
        power_scale = 5.0 * np.ones(8)
        lower = np.concatenate([-np.inf * np.ones(n_acc), np.zeros(8)])
        upper = np.inf * np.ones(n_acc + 8)
        if not self.settings.folding:
            lower[n_acc - 2] = upper[n_acc - 2] = 0.0
        return {"lower": lower, "upper": upper, "scale": np.concatenate([acc_scale, power_scale])}

    # -- seed -----------------------------------------------------------------------------------
    def _seed_motion(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Seed joint motion at normalised times, shifted so that s = 0 is the top of the stroke."""
        genes = self.seed.genes
        period = 1.0 / genes[2]
        q, qd, qdd = sample_joint_motion(np.asarray(s) * period + stroke_top_time(period), genes)
        if not self.settings.folding:
            q[2], qd[2], qdd[2] = 0.0, 0.0, 0.0
        q = np.clip(q.T, self.joint_ranges[:, 0], self.joint_ranges[:, 1])
        return q, qd.T, qdd.T

    def _full_state_guess(self, s: np.ndarray) -> np.ndarray:
        q, qd, _ = self._seed_motion(s)
        if not self.free_flight:
            return np.hstack([q, qd])
        v, period = self.settings.speed_m_s, 1.0 / self.seed.genes[2]
        n = len(s)
        body = np.column_stack([v * period * s, np.zeros(n), np.full(n, self.seed.pitch_rad)])
        body_rate = np.column_stack([np.full(n, v), np.zeros(n), np.zeros(n)])
        return np.hstack([body, q, body_rate, qd])

    def _full_point_guess(self, s: np.ndarray) -> np.ndarray:
        q, qd, qdd = self._seed_motion(s)
        genes = self.seed.genes
        n = len(s)
        Q = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, self.seed.pitch_rad), q])
        Qd = np.column_stack([np.full(n, self.settings.speed_m_s), np.zeros((n, 2)), qd])
        Qdd = np.column_stack([np.zeros((n, 3)), qdd])
        _, tau, _, _ = self.model.inverse_dynamics.map(n)(Q.T, Qd.T, Qdd.T, genes[0:2])
        power = np.asarray(tau).T * qd
        acc = Qdd if self.free_flight else qdd
        return np.hstack([acc, np.maximum(power, 0.0), np.maximum(-power, 0.0)])

    # -- what a solution means ---------------------------------------------------------------------
    objective_description = ("mean of 2 sum_j |tau_j qdot_j| (both wings), split p+ - p- = tau qdot; "
                             "plus rho mean(sum qddot^2) reported as regularisation_W")

    @property
    def joints_are_states(self) -> bool:
        """True when the joint angles are collocated states (not derived from other variables)."""
        return not self.sinusoidal

    def coordinates(self, solution: Any, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Q, Qdot, Qddot (n x 7) of ``solution`` at normalised times ``s`` from its collocation polynomials."""
        col = self.transcription
        x = col.interpolate(solution.start, solution.points, s)
        xdot = col.interpolate(solution.start, solution.points, s, derivative=1) / solution.period_s
        if solution.sinusoid_genes is not None:
            q, qd, qdd = sample_joint_motion(s * solution.period_s + stroke_top_time(solution.period_s),
                                               solution.sinusoid_genes)
            return (np.hstack([x[:, :N_BODY], q.T]), np.hstack([x[:, N_BODY:], qd.T]),
                    np.hstack([xdot[:, N_BODY:], qdd.T]))
        if self.free_flight:
            return x[:, :N_COORDINATES], x[:, N_COORDINATES:], xdot[:, N_COORDINATES:]
        n = len(s)
        speed = self.settings.speed_m_s
        Q = np.column_stack([speed * solution.period_s * s, np.zeros(n), np.full(n, solution.pitch_rad),
                             x[:, :N_JOINTS]])
        Qd = np.column_stack([np.full(n, speed), np.zeros((n, 2)), x[:, N_JOINTS:]])
        Qdd = np.column_stack([np.zeros((n, 3)), xdot[:, N_JOINTS:]])
        return Q, Qd, Qdd

    def instantaneous_power(self, solution: Any, s: np.ndarray, Qd: np.ndarray, tau: np.ndarray,
                            tau_aero: np.ndarray) -> np.ndarray:
        """The objective's power [W] at normalised times ``s`` for motion rates ``Qd`` (n x 7) and one-wing
        joint torques ``tau`` (n x 4): here ``2 sum_j |tau_j qdot_j|``."""
        return power_series(tau, tau_aero, Qd[:, N_BODY:])["abs"]

    def extra_series(self, solution: Any, s: np.ndarray, tau: np.ndarray) -> dict[str, np.ndarray]:
        """Further dense series of a mode (none here)."""
        return {}

    def verification_extras(self, solution: Any, s: np.ndarray, Qd: np.ndarray, tau: np.ndarray) -> dict[str, Any]:
        """Further checks of a mode on the re-simulated motion (none here); a ``checks_passed`` entry, when
        present, must be true for the solution to pass."""
        return {}

    def extra_record(self, solution: Any) -> dict[str, Any]:
        """Further ``solution.json`` entries of a mode (none here)."""
        return {}

    # -- the NLP --------------------------------------------------------------------------------
    compiles_on_first_use = True
    """Whether ``compile="auto"`` compiles this problem kind on a cache miss (about a minute with gcc -O1,
    once per mode: a library serves every seed, speed and folding setting) rather than running CasADi's
    virtual machine."""

    def compile_policy(self, requested: str) -> str:
        """The compile policy a solve of this problem uses for ``requested`` (``auto`` resolved)."""
        if requested != "auto":
            return requested
        return "always" if self.compiles_on_first_use else "cached"

    def design_parameters(self) -> dict[str, tuple[Any, Any, np.ndarray, Any]]:
        """Further global variables of a mode, appended to the parameter vector ``P`` after the period,
        morphology, pitch (and sinusoid genes): name -> (lower, upper, guess, scale).  The wind tunnel's
        speed, fixed by its bounds (a parameter, not a constant of the point model: one compiled library
        serves every speed; IPOPT removes fixed variables)."""
        if self.free_flight:
            return {}
        v = self.settings.speed_m_s
        return {"speed": (v, v, np.array([v]), 10.0)}

    def _point_model(self, n_params: int) -> PointModel:
        """The SX model of one collocation point: dynamics, path constraints, integrands."""
        nx, nu, _ = self.sizes()
        n_acc = nu - 8
        x, u, t, P = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("t"), ca.SX.sym("P", n_params)
        morphology, pitch = P[1:3], P[3]
        speed = P[4] if not self.free_flight else None   # the wind tunnel's speed: a (fixed) parameter
        if self.sinusoidal:
            harmonic = P[4:13]
            q_j, qd_j, qdd_j = harmonic_motion(t + stroke_top_time(P[0]), 1.0 / P[0], harmonic)
            Q, Qd, Qdd = ca.vertcat(x[:N_BODY], q_j), ca.vertcat(x[N_BODY:], qd_j), ca.vertcat(u[:N_BODY], qdd_j)
        elif self.free_flight:
            Q, Qd, Qdd = x[:N_COORDINATES], x[N_COORDINATES:], u[:N_COORDINATES]
        else:
            Q = ca.vertcat(0.0, 0.0, pitch, x[:N_JOINTS])
            Qd = ca.vertcat(speed, 0.0, 0.0, x[N_JOINTS:])
            Qdd = ca.vertcat(0.0, 0.0, 0.0, u[:N_JOINTS])
        reaction, tau, _, _ = self.model.inverse_dynamics(Q, Qd, Qdd, morphology)
        qd = Qd[N_BODY:]
        p_plus, p_minus = u[n_acc:n_acc + 4], u[n_acc + 4:n_acc + 8]
        split = p_plus - p_minus - tau * qd
        weight = self.model.weight_N(self.seed.genes[0])
        path = [split]
        scale = [5.0 * np.ones(4)]
        if self.free_flight:
            path.insert(0, reaction)
            scale.insert(0, body_reaction_scale(weight))
        integrands = [2.0 * ca.sum1(ca.vertcat(p_plus, p_minus)), self.rho * ca.sumsqr(Qdd[N_BODY:])]
        if not self.free_flight:
            integrands.append(reaction)
        lower_bounds = [np.zeros(len(s)) for s in scale]
        upper_bounds = [np.zeros(len(s)) for s in scale]
        if self.sinusoidal:
            # each incidence's amplitude hypot(c, s) within its gene bound (global constraints must be linear,
            # so it is a path constraint: the same at every point); the box alone would allow sqrt(2) times it
            radius = harmonic_bounds(self.gene_lower, self.gene_upper)[2]
            path.append(ca.vertcat(ca.sumsqr(harmonic[SHOULDER_INCIDENCE_HARMONIC]),
                                   ca.sumsqr(harmonic[WRIST_INCIDENCE_HARMONIC])) - radius**2)
            scale.append(radius**2)
            lower_bounds.append(np.full(2, -np.inf))
            upper_bounds.append(np.zeros(2))
        path_expr = ca.vertcat(*path)
        function = ca.Function("flight_point", [x, u, t, P], [ca.vertcat(x[nx // 2:], u[:n_acc]), path_expr,
                                                              ca.vertcat(*integrands)])
        return PointModel(function, np.concatenate(lower_bounds), np.concatenate(upper_bounds), np.concatenate(scale))

    def _held_controls(self) -> np.ndarray | None:
        """Point variables held constant over each interval: the joint accelerations (none for sinusoids)."""
        if self.sinusoidal:
            return None
        n_acc = N_COORDINATES if self.free_flight else N_JOINTS
        return np.arange(n_acc - N_JOINTS, n_acc)

    def _periodic_shift(self, period: Any) -> Any:
        """``X(T) - X(0)`` required: ``V T`` on the forward position in free flight, zero elsewhere."""
        n_x = self.sizes()[0]
        if self.free_flight:
            return ca.vertcat(self.settings.speed_m_s * period, ca.SX.zeros(n_x - 1))
        return ca.SX.zeros(n_x)

    def _constrain_phase(self, problem: TranscribedProblem, X0: Any, scale: np.ndarray) -> None:
        """Fix the time origin: the dihedral rate vanishes at t = 0 (the sinusoid's phase is its own)."""
        if not self.sinusoidal:
            rate = self.sizes()[0] - N_JOINTS   # dihedral rate
            problem.constrain("phase", X0[rate], 0.0, 0.0, scale[rate])

    def build(self) -> tuple[TranscribedProblem, Any, dict[str, Any]]:
        """The transcribed problem, its objective and the symbols needed to decode a solution."""
        settings, seed = self.settings, self.seed
        problem = TranscribedProblem()
        period = problem.variable("T", 1, self.period_bounds[0], self.period_bounds[1], 1.0 / seed.genes[2],
                                  1.0 / seed.genes[2])
        morph_lower = self.gene_lower[:2] if settings.free_morphology else seed.genes[:2]
        morph_upper = self.gene_upper[:2] if settings.free_morphology else seed.genes[:2]
        morphology = problem.variable("morphology", 2, morph_lower, morph_upper, seed.genes[:2], seed.genes[:2])
        if settings.wind_tunnel and settings.pitch_rad is None:
            pitch_lower, pitch_upper = self.config["ocp"]["pitch_range_rad"]
        else:
            pitch_lower = pitch_upper = settings.pitch_rad if settings.pitch_rad is not None else 0.0
        pitch = problem.variable("pitch", 1, pitch_lower, pitch_upper,
                                 float(np.clip(seed.pitch_rad, pitch_lower, pitch_upper)), 0.1)
        params = ["T", "morphology", "pitch"]
        if self.sinusoidal:
            genes = np.clip(seed.genes, self.gene_lower, self.gene_upper)
            if not settings.folding:
                genes[[5, 10]] = 0.0
            lower, upper, _ = harmonic_bounds(self.gene_lower, self.gene_upper, settings.folding)
            guess = harmonic_from_genes(genes)
            problem.variable("sinusoid_genes", 9, lower, upper, guess, np.maximum(np.abs(guess), 0.1))
            params.append("sinusoid_genes")
        for name, (lower, upper, guess, scale) in self.design_parameters().items():
            problem.variable(name, len(guess), lower, upper, guess, scale)
            params.append(name)
        model = self._point_model(sum(problem.blocks[name][1] for name in params))
        info = self._state_info()
        weight = self.model.weight_N(seed.genes[0])
        integral_scale = np.concatenate([[5.0, 0.1], [] if self.free_flight else body_reaction_scale(weight)])
        symbols = transcribe(problem, self.transcription, model, tuple(params), info, self._point_info(),
                             self._state_guess, self._point_guess, integral_scale,
                             constant_per_interval=self._held_controls())
        X0, X_end, means = symbols["X0"][:, 0], symbols["X_end"], symbols["means"]
        problem.constrain("periodicity", X_end - X0 - self._periodic_shift(period), 0.0, 0.0, info["scale"])
        self._constrain_phase(problem, X0, info["scale"])
        if self.free_flight:
            # x and z: nothing depends on where the beat starts (uniform air), so pin both; a free height
            # leaves the KKT system a null direction along which IPOPT's steps can reach 1e14
            problem.constrain("start position", X0[0:2], 0.0, 0.0, 1.0)
        else:
            problem.constrain("cycle-mean balance (lift = weight, thrust = drag, moment = 0)", means[2:5], 0.0, 0.0,
                              body_reaction_scale(weight))
        symbols.update({"T": period, "morphology": morphology, "pitch": pitch, "point_model": model})
        return problem, means[0] + means[1], symbols
