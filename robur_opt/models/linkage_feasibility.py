"""Feasibility of a mechanism design at a flapping amplitude: margins and the nearest singularity.

Conditions checked (margins dimensionless, > 0 feasible; definitions in
:meth:`robur_opt.models.linkage.ParallelLinkage.configuration_margins`):

* design: the rod condition ``L > sqrt(2) b`` (checked when the linkage is built) and the amplitude within
  reach, ``theta_max <= asin((b/a) sin(phi_max))``;
* per configuration along a crank revolution at the half-phase of the amplitude: closure square root
  argument >= 0, ``lambda > 0``, ``|L - lambda| <= 2 a``, and the distance to the parallel singularity
  ``1 + J_phi = 0``.  The dead points ``J_alpha = 0`` at ``cos alpha = 0`` are the stroke reversals of a
  revolving crank (inherent, reported for reference, not a failure).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from robur_opt.models.linkage import ParallelLinkage

MARGIN_NAMES = ("sqrt_argument", "pivot_distance", "lever", "motor_jacobian")


@dataclass(frozen=True)
class MarginAt:
    """Smallest value of one margin over a revolution and the mean input angle where it occurs."""

    margin: float
    alpha_deg: float


@dataclass(frozen=True)
class LinkageFeasibilityReport:
    """Result of :func:`check_design` (angles in degrees, lengths in metres, as printed to users)."""

    a_m: float
    b_m: float
    L_m: float
    rod_condition_margin: float
    max_half_phase_deg: float
    max_amplitude_deg: float
    theta_max_deg: float
    half_phase_deg: float
    margins: dict[str, MarginAt]
    nearest_singularity: str
    feasible: bool

    def as_dict(self) -> dict:
        """Plain-data form for JSON."""
        data = asdict(self)
        data["margins"] = {k: asdict(v) for k, v in self.margins.items()}
        return data


def check_design(link: ParallelLinkage, theta_max_rad: float, samples: int = 3601) -> LinkageFeasibilityReport:
    """Margins of ``link`` over one crank revolution at the half-phase giving amplitude ``theta_max_rad``.

    Raises :class:`robur_opt.models.linkage.LinkageConfigurationError` if the amplitude is out of reach.
    """
    phi = float(link.half_phase_for_amplitude(theta_max_rad))
    alpha = np.linspace(-math.pi, math.pi, samples)
    margins = link.configuration_margins(alpha, phi)
    at = {}
    for name in MARGIN_NAMES:
        values = np.where(np.isfinite(margins[name]), margins[name], -np.inf)
        i = int(np.argmin(values))
        at[name] = MarginAt(margin=float(values[i]), alpha_deg=math.degrees(alpha[i]))
    nearest = (
        f"parallel singularity 1 + J_phi = 0: margin {at['motor_jacobian'].margin:.3g} at alpha = "
        f"{at['motor_jacobian'].alpha_deg:.1f} deg"
    )
    return LinkageFeasibilityReport(
        a_m=link.a,
        b_m=link.b,
        L_m=link.L,
        rod_condition_margin=link.L / (math.sqrt(2.0) * link.b) - 1.0,
        max_half_phase_deg=math.degrees(link.max_half_phase()),
        max_amplitude_deg=math.degrees(link.max_amplitude()),
        theta_max_deg=math.degrees(theta_max_rad),
        half_phase_deg=math.degrees(phi),
        margins=at,
        nearest_singularity=nearest,
        feasible=all(m.margin > 0 for m in at.values()),
    )
