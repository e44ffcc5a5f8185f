"""Quasi-steady force on one strip of a lifting surface (CasADi expressions).

At a strip with chord ``c`` and width ``ds``, the air velocity relative to the surface ``w`` is taken at the
strip's centre of pressure, the point where the force is applied (the caller places it with
:func:`centre_of_pressure` from the quarter-chord flow).  Using one point for both keeps the model
passive: lift is perpendicular to the velocity of its point of application.  (The three-quarter-chord
rule of thin-aerofoil theory would add pitch-rate lift, but without the matching pitch-damping moment it
lets a twisting panel create energy, which an optimiser exploits; it is left out.)  The spanwise part of
``w`` is dropped; with ``w_c = w . e_chord`` and ``w_n = w . e_normal``::

    V     = sqrt(w_c^2 + w_n^2 + eps^2)                     (regularised: smooth at zero relative speed)
    alpha = atan2(w_n, -w_c + delta)                         (full +-180 deg; delta keeps atan2 off (0, 0))
    Re    = V c / nu
    F     = 1/2 rho c ds V [Cl (w_n e_chord - w_c e_normal) + Cd (w_c e_chord + w_n e_normal)]

which is lift ``1/2 rho V^2 c ds Cl`` perpendicular to the in-plane relative wind and drag along it; ``F``
is quadratic in ``w`` and vanishes smoothly as ``w -> 0``.  The force acts at the centre of pressure
``x_cp(alpha)`` of the airfoil model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from robur_opt.models.airfoil import AirfoilModel


@dataclass(frozen=True)
class StripAir:
    """Air properties and regularisation constants."""

    density: float
    kinematic_viscosity: float
    speed_regularisation: float = 1e-3
    angle_regularisation: float = 1e-9
    oswald_efficiency: float = 0.9


@dataclass(frozen=True)
class StripForce:
    """Force on a strip (same axes as the inputs), its centre of pressure and the local flow state."""

    force: Any
    centre_of_pressure_fraction: Any
    alpha: Any
    speed: Any
    reynolds: Any
    cl: Any
    cd: Any
    w_c: Any = None   # the relative wind's chordwise and normal components [m/s]
    w_n: Any = None


def centre_of_pressure(air_velocity: Any, chord_axis: Any, normal_axis: Any, airfoil: AirfoilModel,
                       air: StripAir) -> Any:
    """Chord fraction (from the leading edge) of the centre of pressure for the flow ``air_velocity``."""
    forward = -ca.dot(air_velocity, chord_axis) + air.angle_regularisation
    w_n = ca.dot(air_velocity, normal_axis)
    cos_alpha = forward / ca.sqrt(forward**2 + w_n**2)
    return airfoil.centre_of_pressure(cos_alpha)


def strip_force(
    air_velocity: Any,
    chord_axis: Any,
    normal_axis: Any,
    chord: Any,
    width: Any,
    aspect_ratio: Any,
    airfoil: AirfoilModel,
    air: StripAir,
    flat_plate_aspect_ratio: Any = None,
    weight: Any = None,
) -> StripForce:
    """Quasi-steady force for relative air velocity ``air_velocity`` (air minus surface, 3x1) at 3/4 chord
    (``flat_plate_aspect_ratio``, ``weight``: see :meth:`AirfoilModel.coefficients`)."""
    w_c = ca.dot(air_velocity, chord_axis)
    w_n = ca.dot(air_velocity, normal_axis)
    speed = ca.sqrt(w_c**2 + w_n**2 + air.speed_regularisation**2)
    forward = -w_c + air.angle_regularisation
    alpha = ca.atan2(w_n, forward)
    in_plane = ca.sqrt(forward**2 + w_n**2)
    reynolds = speed * chord / air.kinematic_viscosity
    cl, cd, x_cp = airfoil.coefficients(alpha, reynolds, aspect_ratio, air.oswald_efficiency,
                                        cos_alpha=forward / in_plane, sin_alpha=w_n / in_plane,
                                        flat_plate_aspect_ratio=flat_plate_aspect_ratio, weight=weight)
    scale = 0.5 * air.density * chord * width * speed
    force = scale * (cl * (w_n * chord_axis - w_c * normal_axis) + cd * (w_c * chord_axis + w_n * normal_axis))
    return StripForce(force, x_cp, alpha, speed, reynolds, cl, cd, w_c, w_n)
