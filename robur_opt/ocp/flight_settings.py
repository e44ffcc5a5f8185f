"""What a periodic OCP is asked to solve (:class:`FlightOCPSettings`) and what it starts from (:class:`Seed`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robur_opt.config_schema import OCP_SPEED_RANGE_M_S
from robur_opt.errors import UserInputError
from robur_opt.ocp.objectives import objective_named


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
    """What to solve: speed [m/s], mode and options (see :mod:`robur_opt.ocp.periodic_flight`).

    ``wind_tunnel``: the body held at the speed and ``pitch_rad`` (None: pitch free as a trim variable);
    ``folding``: the wrist sweep free (else pinned at zero); ``free_morphology``: wing area and aspect ratio
    free within the genome's bounds (else the seed's); ``sinusoidal_joints``: the joints the analytic
    sinusoids of :mod:`robur_opt.models.wingbeat` with free genes (free flight only); ``objective``: what the
    problem minimises (:data:`robur_opt.ocp.objectives.OBJECTIVES`)."""

    speed_m_s: float
    wind_tunnel: bool = False
    folding: bool = True
    free_morphology: bool = False
    pitch_rad: float | None = None
    sinusoidal_joints: bool = False
    objective: str = "mean_power"

    def __post_init__(self) -> None:
        objective_named(self.objective)   # one line naming the choices otherwise
        low, high = OCP_SPEED_RANGE_M_S
        if not low <= self.speed_m_s <= high:
            raise UserInputError(f"speed_m_s={self.speed_m_s} must lie in [{low:g}, {high:g}] m/s")
        if self.sinusoidal_joints and self.wind_tunnel:
            raise UserInputError("sinusoidal_joints is a free-flight option (the wind tunnel has no body states)")
