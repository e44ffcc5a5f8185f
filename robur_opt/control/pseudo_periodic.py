"""Pseudo-periodic controller of one parallel mechanism, tracking an arbitrary periodic wing angle.

Control law (differential model ``dtheta/dt = J_alpha dalpha/dt + J_phi dphi/dt``)::

    dtheta_c/dt = K1 (theta_d - theta_measured) + dtheta_d/dt
    dphi/dt     = K2 (phi_d - phi_measured),   phi_d = asin((a/b) sin(max |theta_d| over [t, t + H]))
    dalpha/dt   = (dtheta_c/dt - J_phi dphi/dt) / J_alpha

``J_alpha`` vanishes at the stroke reversals (the dead points ``cos alpha = 0``), where the last line is
0/0.  The division is regularised (an assumption of this implementation, documented here)::

    dalpha/dt = (dtheta_c/dt - J_phi dphi/dt) J_alpha / (J_alpha^2 + eps^2) + eps^2 / (J_alpha^2 + eps^2) omega_0

so that far from a dead point the law above holds exactly and at a dead point the crank keeps its nominal
rate ``omega_0 = 2 pi / T`` (one revolution per beat) and passes through; the rate is saturated at the
motors' speed.  The horizon ``H`` must be shorter than the shorter half-stroke so that ``phi_d`` at each
reversal is the one that reversal needs.

The motors are either ideal velocity sources or position servos with a first-order lag of time constant
``tau`` following a commanded angle that integrates the commanded rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.models.linkage import ParallelLinkage
from robur_opt.models.linkage_trajectory import crank_trajectory
from robur_opt.periodic_signal import FourierSeries


@dataclass(frozen=True)
class PseudoPeriodicController:
    """Gains and regularisation of the pseudo-periodic controller.

    Attributes
    ----------
    theta_gain_per_s:
        ``K1`` [1/s], feedback gain on the flapping-angle error.
    phi_gain_per_s:
        ``K2`` [1/s], gain of the half-phase loop.
    horizon_fraction:
        ``H / T``, look-ahead horizon for ``phi_d`` as a fraction of the period, in (0, 0.5).
    dead_point_jacobian:
        ``eps`` [rad/rad], scale of ``J_alpha`` below which the crank falls back to its nominal rate.
    max_crank_rate_rad_s:
        Saturation of ``|dalpha/dt|`` [rad/s].
    """

    theta_gain_per_s: float = 150.0
    phi_gain_per_s: float = 150.0
    horizon_fraction: float = 0.3
    dead_point_jacobian: float = 0.02
    max_crank_rate_rad_s: float = 2.0 * math.pi * 40.0

    def __post_init__(self) -> None:
        checks = {
            "theta_gain_per_s": (self.theta_gain_per_s, 0.0, math.inf),
            "phi_gain_per_s": (self.phi_gain_per_s, 0.0, math.inf),
            "horizon_fraction": (self.horizon_fraction, 0.0, 0.5),
            "dead_point_jacobian": (self.dead_point_jacobian, 0.0, math.inf),
            "max_crank_rate_rad_s": (self.max_crank_rate_rad_s, 0.0, math.inf),
        }
        for name, (value, low, high) in checks.items():
            if not (math.isfinite(value) and low < value < high):
                raise UserInputError(f"{name}={value!r} must lie in ({low}, {high})")


@dataclass(frozen=True)
class TrackingResult:
    """Closed-loop simulation output; errors are measured over the last period."""

    t: np.ndarray
    theta: np.ndarray
    theta_target: np.ndarray
    alpha: np.ndarray
    phi: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    rms_error_rad: float
    max_error_rad: float


def _target_half_phase_table(
    link: ParallelLinkage, target: FourierSeries, horizon_fraction: float, samples_per_period: int
) -> tuple[np.ndarray, np.ndarray]:
    """``phi_d`` over one period on a uniform grid (it depends only on the phase)."""
    period = target.period
    grid = np.arange(samples_per_period + 1) * period / samples_per_period
    lookahead = np.linspace(0.0, horizon_fraction * period, 41)
    peak = np.max(np.abs(target.value(grid[:, None] + lookahead[None, :])), axis=1)
    peak = np.minimum(peak, link.max_amplitude())
    return grid, link.half_phase_for_amplitude(peak)


def simulate_pseudo_periodic(
    link: ParallelLinkage,
    target: FourierSeries,
    controller: PseudoPeriodicController | None = None,
    periods: int = 4,
    steps_per_period: int = 2000,
    actuator_time_constant_s: float = 0.0,
    initial_alpha_error_rad: float = 0.0,
    initial_phi_error_rad: float = 0.0,
) -> TrackingResult:
    """Simulate the closed loop by fixed-step RK4 and report the tracking error over the last period.

    Parameters
    ----------
    link:
        The mechanism.
    target:
        Periodic wing-angle target ``theta_d(t)`` [rad].
    controller:
        Gains (defaults of :class:`PseudoPeriodicController` if omitted).
    periods:
        Number of wingbeats simulated (>= 2).
    steps_per_period:
        RK4 steps per period (>= 100).
    actuator_time_constant_s:
        0 for ideal velocity-source motors, else the first-order lag [s] of position-servoed motors.
    initial_alpha_error_rad, initial_phi_error_rad:
        Offsets of the initial crank state from the one that tracks exactly [rad].
    """
    controller = controller or PseudoPeriodicController()
    if periods < 2:
        raise UserInputError(f"periods={periods} must be >= 2")
    if steps_per_period < 100:
        raise UserInputError(f"steps_per_period={steps_per_period} must be >= 100")
    if not (math.isfinite(actuator_time_constant_s) and actuator_time_constant_s >= 0):
        raise UserInputError(f"actuator_time_constant_s={actuator_time_constant_s!r} must be >= 0")
    period = target.period
    nominal_rate = 2.0 * math.pi / period
    grid, phi_table = _target_half_phase_table(link, target, controller.horizon_fraction, 2000)
    eps2 = controller.dead_point_jacobian**2
    lagged = actuator_time_constant_s > 0

    def commanded_rates(t: float, alpha: float, phi: float) -> tuple[float, float, dict[str, np.ndarray]]:
        values = link.evaluate(alpha, phi)
        j_alpha, j_phi = float(values["J_alpha"]), float(values["J_phi"])
        phi_target = float(np.interp(t % period, grid, phi_table))
        phi_rate = controller.phi_gain_per_s * (phi_target - phi)
        theta_rate = controller.theta_gain_per_s * (float(target.value(t)) - float(values["theta"]))
        theta_rate += float(target.derivative(t))
        denominator = j_alpha**2 + eps2
        alpha_rate = (theta_rate - j_phi * phi_rate) * j_alpha / denominator + eps2 / denominator * nominal_rate
        alpha_rate = float(np.clip(alpha_rate, -controller.max_crank_rate_rad_s, controller.max_crank_rate_rad_s))
        return alpha_rate, phi_rate, values

    def rhs(t: float, state: np.ndarray) -> np.ndarray:
        alpha, phi = float(state[0]), float(state[1])
        alpha_rate, phi_rate, values = commanded_rates(t, alpha, phi)
        if not lagged:
            return np.array([alpha_rate, phi_rate])
        j_alpha, j_phi = float(values["J_alpha"]), float(values["J_phi"])
        u = np.array([float(values["u1"]), float(values["u2"])])
        commanded_u_rate = np.array(
            [(1 - j_alpha) * alpha_rate - (1 + j_phi) * phi_rate, (1 + j_alpha) * alpha_rate + (1 + j_phi) * phi_rate]
        )
        u_rate = (state[2:4] - u) / actuator_time_constant_s
        alpha_dot = 0.5 * (u_rate[0] + u_rate[1])
        phi_dot = (-(1 + j_alpha) * u_rate[0] + (1 - j_alpha) * u_rate[1]) / (2.0 * (1 + j_phi))
        return np.array([alpha_dot, phi_dot, commanded_u_rate[0], commanded_u_rate[1]])

    start = crank_trajectory(link, np.linspace(0.0, period, 401), target.value(np.linspace(0.0, period, 401)), period)
    alpha0 = float(start.alpha[0]) + initial_alpha_error_rad
    phi0 = float(start.phi[0]) + initial_phi_error_rad
    state = np.array([alpha0, phi0])
    if lagged:
        u1_0, u2_0 = link.motor_angles(alpha0, phi0)
        state = np.array([alpha0, phi0, float(u1_0), float(u2_0)])
    dt = period / steps_per_period
    n_steps = periods * steps_per_period
    history = np.empty((n_steps + 1, state.size))
    history[0] = state
    for k in range(n_steps):
        t = k * dt
        k1 = rhs(t, state)
        k2 = rhs(t + dt / 2, state + dt / 2 * k1)
        k3 = rhs(t + dt / 2, state + dt / 2 * k2)
        k4 = rhs(t + dt, state + dt * k3)
        state = state + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        history[k + 1] = state
    t = np.arange(n_steps + 1) * dt
    alpha, phi = history[:, 0], history[:, 1]
    values = link.evaluate(alpha, phi)
    theta_target = target.value(t)
    last = t >= t[-1] - period - 1e-12
    error = values["theta"][last] - theta_target[last]
    return TrackingResult(
        t=t,
        theta=values["theta"],
        theta_target=theta_target,
        alpha=alpha,
        phi=phi,
        u1=values["u1"],
        u2=values["u2"],
        rms_error_rad=float(np.sqrt(np.mean(error**2))),
        max_error_rad=float(np.max(np.abs(error))),
    )
