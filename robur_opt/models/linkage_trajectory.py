"""Wing trajectory -> crank inputs and motor angles for one elementary parallel mechanism.

Inverse kinematics in closed form (derived in ``docs/linkage.md``): for a target flapping angle ``theta`` and a
chosen half-phase ``phi``, the pivot distance is ``lambda = L - 2 a sin(theta)`` and squaring the closure
``R = lambda - 2 b sin(alpha) sin(phi)`` gives::

    sin(alpha) = (lambda^2 - L^2 + 4 b^2 sin^2 phi) / (4 b lambda sin phi)

valid where ``|sin(alpha)| <= 1`` and ``lambda - 2 b sin(alpha) sin(phi) >= 0``.  ``theta`` decreases with
``alpha`` on ``[-pi/2, pi/2]`` (the downstroke branch) and increases on ``[pi/2, 3 pi/2]`` (upstroke).

Two crank modes:

* ``revolving``: the crank turns one revolution per wingbeat; the half-phase moves smoothly (raised-cosine)
  between the value that gives the top amplitude at the top reversal and the one that gives the bottom
  amplitude at the bottom reversal, so up- and downstroke amplitudes may differ.  Needs a target with one
  maximum and one minimum per period.
* ``oscillating``: the half-phase is constant, with a headroom above the largest ``|theta|`` so that the
  crank stays off the dead points, and the crank swings inside ``(-pi/2, pi/2)``.  Works for any target
  within reach, including ones with several reversals per period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.models.linkage import LinkageConfigurationError, ParallelLinkage

CrankMode = Literal["revolving", "oscillating"]


@dataclass(frozen=True)
class CrankTrajectory:
    """Crank inputs and motor angles along a sampled wing trajectory (all arrays of one length, radians)."""

    t: np.ndarray
    theta: np.ndarray
    alpha: np.ndarray
    phi: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    mode: str


def crank_angle_for_theta(
    link: ParallelLinkage, theta: np.ndarray, phi: np.ndarray, upstroke: np.ndarray
) -> np.ndarray:
    """Mean input angle ``alpha`` [rad] that gives flapping angle ``theta`` at half-phase ``phi`` (> 0).

    ``upstroke`` selects the branch ``[pi/2, 3 pi/2]`` (True) or ``[-pi/2, pi/2]`` (False).  Raises
    :class:`LinkageConfigurationError` where ``theta`` is out of reach for that ``phi``.
    """
    theta, phi, upstroke = np.broadcast_arrays(np.asarray(theta, float), np.asarray(phi, float), upstroke)
    if np.any(phi <= 0):
        raise LinkageConfigurationError("crank_angle_for_theta: phi must be > 0 rad (phi = 0 locks the wing at 0)")
    lam = link.L - 2.0 * link.a * np.sin(theta)
    beta = 2.0 * link.b * np.sin(phi)
    sin_alpha = (lam**2 - link.L**2 + beta**2) / (2.0 * lam * beta)
    reachable = (np.abs(sin_alpha) <= 1.0 + 1e-12) & (lam - beta * np.clip(sin_alpha, -1, 1) >= -1e-12) & (lam > 0)
    if not np.all(reachable):
        bad = np.flatnonzero(~reachable.ravel())[0]
        raise LinkageConfigurationError(
            f"theta={math.degrees(theta.ravel()[bad]):.4g} deg is out of reach at phi="
            f"{math.degrees(phi.ravel()[bad]):.4g} deg (amplitude {math.degrees(link.amplitude(phi.ravel()[bad])):.4g} "
            f"deg) for a={link.a:g} m, b={link.b:g} m, L={link.L:g} m"
        )
    principal = np.arcsin(np.clip(sin_alpha, -1.0, 1.0))
    return np.where(upstroke, math.pi - principal, principal)


def _raised_cosine_half_phase(
    t: np.ndarray, period: float, t_top: float, t_bottom: float, phi_top: float, phi_bottom: float
) -> np.ndarray:
    """Half-phase moving by a raised cosine from ``phi_top`` at ``t_top`` to ``phi_bottom`` at ``t_bottom``
    and back, periodic in ``period``."""
    down_duration = (t_bottom - t_top) % period
    up_duration = period - down_duration
    since_top = (t - t_top) % period
    in_down = since_top <= down_duration
    fraction = np.where(in_down, since_top / down_duration, (since_top - down_duration) / up_duration)
    blend = 0.5 * (1.0 - np.cos(math.pi * fraction))
    return np.where(in_down, phi_top + (phi_bottom - phi_top) * blend, phi_bottom + (phi_top - phi_bottom) * blend)


def crank_trajectory(
    link: ParallelLinkage,
    t: np.ndarray,
    theta: np.ndarray,
    period: float,
    mode: CrankMode = "revolving",
    oscillation_headroom_rad: float = math.radians(3.0),
) -> CrankTrajectory:
    """Crank inputs ``alpha(t), phi(t)`` and motor angles ``u1(t), u2(t)`` producing ``theta(t)``.

    Parameters
    ----------
    link:
        The mechanism.
    t:
        Sample times [s], increasing, covering whole periods or part of them; the target must be periodic.
    theta:
        Target flapping angle at ``t`` [rad].
    period:
        Wingbeat period [s] (> 0).
    mode:
        ``"revolving"`` (one crank revolution per beat) or ``"oscillating"`` (see the module docstring).
    oscillation_headroom_rad:
        Oscillating mode only: the mechanism's amplitude exceeds ``max|theta|`` by this much [rad].
    """
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    if t.shape != theta.shape or t.ndim != 1 or t.size < 4:
        raise UserInputError("t and theta must be 1-D arrays of equal length >= 4")
    if not (math.isfinite(period) and period > 0):
        raise UserInputError(f"period={period!r} s must be finite and > 0")
    if mode == "oscillating":
        reach = link.max_amplitude()
        amplitude = float(np.max(np.abs(theta))) + oscillation_headroom_rad
        if amplitude > reach:
            raise LinkageConfigurationError(
                f"oscillating crank needs an amplitude of {math.degrees(amplitude):.4g} deg (max |theta| plus "
                f"headroom) but the mechanism reaches {math.degrees(reach):.4g} deg"
            )
        phi = np.full_like(theta, float(link.half_phase_for_amplitude(amplitude)))
        alpha = crank_angle_for_theta(link, theta, phi, np.zeros(theta.shape, dtype=bool))
    elif mode == "revolving":
        phase = (t % period) / period
        order = np.argsort(phase)
        i_top, i_bottom = order[np.argmax(theta[order])], order[np.argmin(theta[order])]
        t_top, t_bottom = float(t[i_top] % period), float(t[i_bottom] % period)
        theta_top, theta_bottom = float(theta[i_top]), float(theta[i_bottom])
        if not (theta_top > 0 > theta_bottom):
            raise LinkageConfigurationError(
                "revolving crank: the target must pass through zero with a positive top and a negative bottom "
                f"(got top {math.degrees(theta_top):.4g} deg, bottom {math.degrees(theta_bottom):.4g} deg); "
                "use mode='oscillating'"
            )
        phi_top = float(link.half_phase_for_amplitude(theta_top))
        phi_bottom = float(link.half_phase_for_amplitude(-theta_bottom))
        phi = _raised_cosine_half_phase(t, period, t_top, t_bottom, phi_top, phi_bottom)
        down_duration = (t_bottom - t_top) % period
        since_top = (t - t_top) % period
        upstroke = since_top > down_duration
        monotone_check = np.diff(theta[np.argsort(since_top)])
        down_mask = np.sort(since_top)[1:] <= down_duration
        if np.any(monotone_check[down_mask] > 1e-12) or np.any(monotone_check[~down_mask] < -1e-12):
            raise LinkageConfigurationError(
                "revolving crank: the target has more than one reversal per half-stroke; use mode='oscillating'"
            )
        alpha = crank_angle_for_theta(link, theta, phi, upstroke)
        # Each beat spans alpha in [-pi/2, 3 pi/2] from its top reversal; add one turn per beat elapsed,
        # counted from the beat of the first sample.
        beats = np.floor((t - t_top) / period)
        alpha = alpha + 2.0 * math.pi * (beats - beats[0])
    else:
        raise UserInputError(f"mode={mode!r} must be 'revolving' or 'oscillating'")
    u1, u2 = link.motor_angles(alpha, phi)
    return CrankTrajectory(t=t, theta=theta, alpha=alpha, phi=phi, u1=u1, u2=u2, mode=mode)
