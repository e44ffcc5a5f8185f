"""Kinematic and differential model of the rod-crank parallel flapping mechanism.

The wing-beating system has two identical elementary parallel mechanisms (front: dihedral, rear: shoulder
incidence through bevel gears, see :mod:`robur_opt.models.wing_drive`).  Each is modelled by its
kinematically equivalent 3-rod chain (derivation in ``docs/linkage.md``):

* crank 1 of length ``b`` at absolute angle ``alpha1`` about a pivot at the origin,
* crank 2 of length ``b`` at absolute angle ``alpha2`` about a pivot at ``(lambda, 0)``,
* a rod of length ``L`` joining the two crank tips,
* a wing lever of length ``a`` on each side; the pivots' distance ``lambda`` sets the flapping angle
  through ``L - lambda = 2 a sin(theta)``.

Reduced inputs: ``alpha = (alpha1 + alpha2)/2`` (mean input angle), ``phi = (alpha2 - alpha1)/2``
(half-phase).  Closed forms derived here (each checked against CasADi's automatic derivative and a central
difference in ``tests/test_linkage.py``)::

    R       = sqrt(L^2 - 4 b^2 cos^2(alpha) sin^2(phi))          (rod-closure square root)
    lambda  = 2 b sin(alpha) sin(phi) + R
    theta   = asin((L - lambda) / (2 a))
    dlambda/dalpha = 2 b cos(alpha) sin(phi) lambda / R
    dlambda/dphi   = 2 b cos(phi) (lambda sin(alpha) - 2 b sin(phi)) / R
    J_alpha = -dlambda/dalpha / (2 a cos(theta)),  J_phi = -dlambda/dphi / (2 a cos(theta))
    u1 = alpha1 - pi/2 - theta,  u2 = alpha2 - pi/2 + theta     (motor angles at J3, J4, measured on
                                                                 housings carried by the wing levers)
    dtheta/du1 = (J_alpha - J_phi) / (2 (1 + J_phi)),  dtheta/du2 = (J_alpha + J_phi) / (2 (1 + J_phi))

All angles are radians, all lengths metres.  Every expression is written once, in CasADi, on symbols or
numbers alike; the numeric methods of :class:`ParallelLinkage` evaluate compiled CasADi Functions on
numpy arrays of any shape.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.errors import UserInputError

ROD_CONDITION_FACTOR = math.sqrt(2.0)
"""The published design condition is ``L > sqrt(2) b``: it keeps the closure square root real and
``lambda > 0`` for every mean input angle whenever the half-phase satisfies ``|phi| <= pi/4``."""

DESIGN_HALF_PHASE_LIMIT_RAD = math.pi / 4.0
"""Half-phase range assumed by the rod condition ``L > sqrt(2) b`` (cranks at most 90 degrees apart)."""


class LinkageDesignError(UserInputError):
    """Raised when mechanism dimensions a, b, L violate a design condition."""


class LinkageConfigurationError(UserInputError):
    """Raised when a requested configuration or trajectory is outside what the mechanism can reach."""


# ----------------------------------------------------------------------------------------------------
# The expressions, written once (CasADi SX/MX/DM or plain floats)
# ----------------------------------------------------------------------------------------------------


def sqrt_argument(alpha: Any, phi: Any, b: Any, L: Any) -> Any:
    """Argument of the rod-closure square root, ``L^2 - 4 b^2 cos^2(alpha) sin^2(phi)`` [m^2]."""
    return L**2 - 4.0 * b**2 * ca.cos(alpha) ** 2 * ca.sin(phi) ** 2


def pivot_distance(alpha: Any, phi: Any, b: Any, L: Any) -> Any:
    """Distance ``lambda`` between the crank pivots along the horizontal axis [m]."""
    return 2.0 * b * ca.sin(alpha) * ca.sin(phi) + ca.sqrt(sqrt_argument(alpha, phi, b, L))


def flapping_angle(alpha: Any, phi: Any, a: Any, b: Any, L: Any) -> Any:
    """Flapping angle ``theta = asin((L - lambda) / (2 a))`` [rad]."""
    return ca.asin((L - pivot_distance(alpha, phi, b, L)) / (2.0 * a))


def motor_angles_expr(alpha: Any, phi: Any, a: Any, b: Any, L: Any) -> tuple[Any, Any]:
    """Motor angles ``(u1, u2)`` [rad] at joints J3, J4 for reduced inputs ``(alpha, phi)``."""
    theta = flapping_angle(alpha, phi, a, b, L)
    u1 = (alpha - phi) - math.pi / 2.0 - theta
    u2 = (alpha + phi) - math.pi / 2.0 + theta
    return u1, u2


def jacobians_expr(alpha: Any, phi: Any, a: Any, b: Any, L: Any) -> tuple[Any, Any]:
    """Closed-form ``(J_alpha, J_phi) = (dtheta/dalpha, dtheta/dphi)`` [rad/rad]."""
    root = ca.sqrt(sqrt_argument(alpha, phi, b, L))
    lam = 2.0 * b * ca.sin(alpha) * ca.sin(phi) + root
    sin_theta = (L - lam) / (2.0 * a)
    cos_theta = ca.sqrt(1.0 - sin_theta**2)
    dlam_dalpha = 2.0 * b * ca.cos(alpha) * ca.sin(phi) * lam / root
    dlam_dphi = 2.0 * b * ca.cos(phi) * (lam * ca.sin(alpha) - 2.0 * b * ca.sin(phi)) / root
    return -dlam_dalpha / (2.0 * a * cos_theta), -dlam_dphi / (2.0 * a * cos_theta)


def motor_jacobian_expr(alpha: Any, phi: Any, a: Any, b: Any, L: Any) -> tuple[Any, Any]:
    """Closed-form motor-to-wing Jacobian ``(dtheta/du1, dtheta/du2)`` [rad/rad].

    From ``du1 = (1 - J_alpha) dalpha - (1 + J_phi) dphi`` and ``du2 = (1 + J_alpha) dalpha + (1 + J_phi) dphi``
    (determinant ``2 (1 + J_phi)``): it is undefined where ``1 + J_phi = 0`` (a parallel singularity: the
    motors locked, the mechanism can still move) and unbounded near it.
    """
    j_alpha, j_phi = jacobians_expr(alpha, phi, a, b, L)
    denominator = 2.0 * (1.0 + j_phi)
    return (j_alpha - j_phi) / denominator, (j_alpha + j_phi) / denominator


# ----------------------------------------------------------------------------------------------------
# One compiled function serves every design (a, b, L are inputs)
# ----------------------------------------------------------------------------------------------------

LINKAGE_OUTPUTS = ("lam", "theta", "u1", "u2", "J_alpha", "J_phi", "dtheta_du1", "dtheta_du2", "sqrt_arg")
"""The outputs of :func:`linkage_function`, in order."""


@functools.lru_cache(maxsize=1)
def linkage_function() -> ca.Function:
    """CasADi Function ``(alpha, phi, a, b, L) -> (lam, theta, u1, u2, J_alpha, J_phi, dtheta_du1,
    dtheta_du2, sqrt_arg)`` on scalars; call it with row vectors to evaluate many points at once."""
    alpha, phi, a, b, L = (ca.SX.sym(n) for n in ("alpha", "phi", "a", "b", "L"))
    lam = pivot_distance(alpha, phi, b, L)
    theta = flapping_angle(alpha, phi, a, b, L)
    u1, u2 = motor_angles_expr(alpha, phi, a, b, L)
    j_alpha, j_phi = jacobians_expr(alpha, phi, a, b, L)
    dth_du1, dth_du2 = motor_jacobian_expr(alpha, phi, a, b, L)
    outputs = [lam, theta, u1, u2, j_alpha, j_phi, dth_du1, dth_du2, sqrt_argument(alpha, phi, b, L)]
    return ca.Function(
        "parallel_linkage", [alpha, phi, a, b, L], outputs, ["alpha", "phi", "a", "b", "L"], list(LINKAGE_OUTPUTS)
    )


def _evaluate(alpha: Any, phi: Any, a: float, b: float, L: float) -> dict[str, np.ndarray]:
    """Evaluate every linkage output on broadcast numpy arrays; returns arrays of the broadcast shape."""
    alpha_arr, phi_arr = np.broadcast_arrays(np.asarray(alpha, dtype=float), np.asarray(phi, dtype=float))
    shape = alpha_arr.shape
    flat_alpha = alpha_arr.reshape(1, -1)
    flat_phi = phi_arr.reshape(1, -1)
    if flat_alpha.size == 0:
        return {name: np.zeros(shape) for name in LINKAGE_OUTPUTS}
    with np.errstate(invalid="ignore"):
        results = linkage_function()(flat_alpha, flat_phi, a, b, L)
    return {name: np.asarray(value).reshape(shape) for name, value in zip(LINKAGE_OUTPUTS, results)}


# ----------------------------------------------------------------------------------------------------
# The design object
# ----------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ParallelLinkage:
    """One elementary rod-crank parallel mechanism of the flapping drive.

    Parameters
    ----------
    a:
        Wing lever length [m].
    b:
        Crank length [m].
    L:
        Rod length [m]; must satisfy the design condition ``L > sqrt(2) b``.
    """

    a: float
    b: float
    L: float

    def __post_init__(self) -> None:
        for name in ("a", "b", "L"):
            value = getattr(self, name)
            if not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(value) or value <= 0:
                raise LinkageDesignError(
                    f"linkage dimension {name}={value!r} m is invalid: a, b and L must be finite and > 0 "
                    f"(got a={self.a!r}, b={self.b!r}, L={self.L!r})"
                )
            object.__setattr__(self, name, float(value))
        if not self.L > ROD_CONDITION_FACTOR * self.b:
            raise LinkageDesignError(
                f"rod condition L > sqrt(2) b violated: a={self.a:g} m, b={self.b:g} m, L={self.L:g} m "
                f"(L must exceed {ROD_CONDITION_FACTOR * self.b:g} m); with L <= sqrt(2) b the closure square "
                f"root turns imaginary for some mean input angle at half-phases |phi| <= 45 deg"
            )

    # -- forward kinematics ------------------------------------------------------------------------
    def lam(self, alpha: Any, phi: Any) -> np.ndarray:
        """Pivot distance ``lambda(alpha, phi)`` [m]."""
        return _evaluate(alpha, phi, self.a, self.b, self.L)["lam"]

    def theta(self, alpha: Any, phi: Any) -> np.ndarray:
        """Flapping angle ``theta(alpha, phi)`` [rad]; NaN where the configuration cannot be assembled."""
        return _evaluate(alpha, phi, self.a, self.b, self.L)["theta"]

    def motor_angles(self, alpha: Any, phi: Any) -> tuple[np.ndarray, np.ndarray]:
        """Motor angles ``(u1, u2)`` [rad] for reduced inputs ``(alpha, phi)``."""
        values = _evaluate(alpha, phi, self.a, self.b, self.L)
        return values["u1"], values["u2"]

    def jacobians(self, alpha: Any, phi: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(J_alpha, J_phi) = (dtheta/dalpha, dtheta/dphi)`` [rad/rad]."""
        values = _evaluate(alpha, phi, self.a, self.b, self.L)
        return values["J_alpha"], values["J_phi"]

    def motor_jacobian(self, alpha: Any, phi: Any) -> tuple[np.ndarray, np.ndarray]:
        """Motor-to-wing Jacobian ``(dtheta/du1, dtheta/du2)`` [rad/rad]."""
        values = _evaluate(alpha, phi, self.a, self.b, self.L)
        return values["dtheta_du1"], values["dtheta_du2"]

    def evaluate(self, alpha: Any, phi: Any) -> dict[str, np.ndarray]:
        """Every output at once: ``lam, theta, u1, u2, J_alpha, J_phi, dtheta_du1, dtheta_du2, sqrt_arg``."""
        return _evaluate(alpha, phi, self.a, self.b, self.L)

    # -- statics -----------------------------------------------------------------------------------
    def motor_torques(self, alpha: Any, phi: Any, wing_torque: Any) -> tuple[np.ndarray, np.ndarray]:
        """Motor torques ``(tau1, tau2)`` [N m] that deliver a required torque at the wing lever.

        ``wing_torque`` is the torque the lever must exert about the flapping axis (positive in the sense
        of increasing theta); virtual work ``tau1 du1 + tau2 du2 = wing_torque dtheta`` gives
        ``tau_i = wing_torque dtheta/du_i``, so motor power equals wing power at every instant.
        """
        d1, d2 = self.motor_jacobian(alpha, phi)
        torque = np.asarray(wing_torque, dtype=float)
        return torque * d1, torque * d2

    # -- inverse kinematics ------------------------------------------------------------------------
    def from_motor_angles(
        self, u1: Any, u2: Any, phi_guess: Any = None, tolerance: float = 1e-13, max_iterations: int = 60
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reduced inputs and flapping angle ``(alpha, phi, theta)`` from motor angles ``(u1, u2)`` [rad].

        ``alpha = (u1 + u2)/2 + pi/2`` exactly; ``phi`` solves ``phi + theta(alpha, phi) = (u2 - u1)/2`` by a
        damped Newton iteration (derivative ``1 + J_phi``) from ``phi_guess`` (default: the solution of the
        linearised equation about ``phi = (u2 - u1)/4``).  The assembly mode returned is the one connected to
        ``phi_guess``; it is unique inside the working region ``1 + J_phi > 0``.
        """
        u1_arr, u2_arr = np.broadcast_arrays(np.asarray(u1, dtype=float), np.asarray(u2, dtype=float))
        alpha = 0.5 * (u1_arr + u2_arr) + math.pi / 2.0
        target = 0.5 * (u2_arr - u1_arr)
        phi = np.full(alpha.shape, np.nan)
        phi[...] = 0.5 * target if phi_guess is None else np.broadcast_to(np.asarray(phi_guess, float), alpha.shape)
        converged = np.zeros(alpha.shape, dtype=bool)
        for _ in range(max_iterations):
            values = self.evaluate(alpha, phi)
            residual = phi + values["theta"] - target
            slope = 1.0 + values["J_phi"]
            converged = np.abs(residual) < tolerance
            if np.all(converged):
                break
            step = np.where(np.abs(slope) > 1e-9, residual / slope, np.sign(residual) * 1e-3)
            step = np.clip(step, -0.2, 0.2)
            phi = np.where(converged, phi, phi - step)
        else:
            values = self.evaluate(alpha, phi)
            converged = np.abs(phi + values["theta"] - target) < 1e3 * tolerance
        if not np.all(converged):
            bad = np.flatnonzero(~converged.ravel())[0]
            raise LinkageConfigurationError(
                f"from_motor_angles: no assembly found for u1={u1_arr.ravel()[bad]:.6g} rad, "
                f"u2={u2_arr.ravel()[bad]:.6g} rad with a={self.a:g} m, b={self.b:g} m, L={self.L:g} m"
            )
        theta = self.evaluate(alpha, phi)["theta"]
        return alpha, phi, theta

    # -- amplitude law -----------------------------------------------------------------------------
    def amplitude(self, phi: Any) -> np.ndarray:
        """Flapping amplitude at constant half-phase: ``asin((b/a) sin phi)`` [rad] (extremes at
        ``cos(alpha) = 0``); NaN where ``(b/a)|sin phi| > 1``."""
        ratio = self.b / self.a * np.sin(np.asarray(phi, dtype=float))
        with np.errstate(invalid="ignore"):
            return np.where(np.abs(ratio) <= 1.0, np.arcsin(np.clip(ratio, -1.0, 1.0)), np.nan)

    def half_phase_for_amplitude(self, theta_max: Any) -> np.ndarray:
        """Half-phase ``phi = asin((a/b) sin theta_max)`` [rad] giving amplitude ``theta_max`` [rad].

        Raises :class:`LinkageConfigurationError` naming the reachable range if ``theta_max`` exceeds it.
        """
        theta_max_arr = np.asarray(theta_max, dtype=float)
        reach = self.max_amplitude()
        if np.any(np.abs(theta_max_arr) > reach + 1e-15) or np.any(~np.isfinite(theta_max_arr)):
            raise LinkageConfigurationError(
                f"theta_max={np.degrees(np.max(np.abs(theta_max_arr))):.4g} deg is out of reach: with a={self.a:g} m, "
                f"b={self.b:g} m, L={self.L:g} m the amplitude must lie in [0, {math.degrees(reach):.4g}] deg"
            )
        return np.arcsin(np.clip(self.a / self.b * np.sin(theta_max_arr), -1.0, 1.0))

    def max_half_phase(self) -> float:
        """Largest half-phase [rad] for which every mean input angle assembles: ``2 b sin(phi) < L`` keeps the
        square root real and ``lambda > 0``; ``b sin(phi) <= a`` keeps ``|L - lambda| <= 2 a``."""
        limit = min(1.0, self.L / (2.0 * self.b), self.a / self.b)
        return math.asin(limit) if limit < 1.0 else math.pi / 2.0

    def max_amplitude(self) -> float:
        """Largest flapping amplitude [rad] reachable with a constant half-phase over a full revolution."""
        return math.asin(min(1.0, self.b / self.a * math.sin(self.max_half_phase())))

    # -- feasibility -------------------------------------------------------------------------------
    def configuration_margins(self, alpha: Any, phi: Any) -> dict[str, np.ndarray]:
        """Dimensionless margins to the per-configuration conditions and singular sets (>0 is feasible).

        ``sqrt_argument``: ``(L^2 - 4 b^2 cos^2 alpha sin^2 phi) / L^2``; ``pivot_distance``: ``lambda / L``;
        ``lever``: ``1 - |L - lambda| / (2 a)``; ``dead_point``: ``|cos alpha|`` (``J_alpha = 0`` at
        ``cos alpha = 0``, the stroke reversals); ``motor_jacobian``: ``1 + J_phi`` (the parallel singularity
        where the motor Jacobian is undefined).
        """
        values = self.evaluate(alpha, phi)
        alpha_arr = np.broadcast_to(np.asarray(alpha, float), values["lam"].shape)
        return {
            "sqrt_argument": values["sqrt_arg"] / self.L**2,
            "pivot_distance": values["lam"] / self.L,
            "lever": 1.0 - np.abs(self.L - values["lam"]) / (2.0 * self.a),
            "dead_point": np.abs(np.cos(alpha_arr)),
            "motor_jacobian": 1.0 + values["J_phi"],
        }

    def symbolic(self, alpha: Any, phi: Any) -> dict[str, Any]:
        """CasADi expressions of every output for this design on symbols ``alpha, phi`` (for the OCP)."""
        outputs = linkage_function()(alpha, phi, self.a, self.b, self.L)
        return dict(zip(LINKAGE_OUTPUTS, outputs))

    def as_dict(self) -> dict[str, float]:
        """Dimensions as ``{a_m, b_m, L_m}``."""
        return {"a_m": self.a, "b_m": self.b, "L_m": self.L}
