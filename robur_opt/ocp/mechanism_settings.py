"""What the mechanism-in-the-loop OCP is given: the drive, the motor, the crank modes, the margins it holds.

Defaults (assumed, see :mod:`robur_opt.ocp.modes.mechanism`): a margin of 0.05 to the parallel
singularity (``1 + J_phi``), the lever within +-78.5 deg, the motor limits held 2 % inside (what the checked
points cannot see; the re-simulation checks the limits themselves), each mechanism's gear ratio free within
the motor's ``gear_ratio_range`` unless ``gear_ratio_bounds`` says otherwise.

The linkage lengths ``a, b, L`` of each mechanism are the drive's (``mechanism.toml``) unless
``linkage_bounds`` makes them design variables (``robur-opt solve --mechanism --free-linkage`` uses
:data:`DEFAULT_LINKAGE_BOUNDS`): then the OCP also holds the rod condition ``L >= sqrt(2) b`` (which the
published design rule and :class:`robur_opt.models.linkage.ParallelLinkage` require), the closure's square
root real with a margin (``sqrt_arg / L^2 >= min_closure`` at every point: the mechanism assembles), besides
the singularity and lever-reach margins it always holds (docs/linkage.md derives each condition).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

from robur_opt.errors import UserInputError
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.wing_drive import WingDrive

CRANK_MODES = ("revolving", "oscillating")
LINKAGE_KEYS = ("a_m", "b_m", "L_m")
DEFAULT_LINKAGE_BOUNDS = {name: {"a_m": (0.015, 0.030), "b_m": (0.010, 0.030), "L_m": (0.020, 0.080)}
                          for name in ("front", "rear")}
"""Lengths [m] a design may take when they are free (assumed): the lever ``a`` at most 30 mm (inside a
fuselage about 60 mm wide) and at least 15 mm, the crank ``b`` 10-30 mm (a motor horn), the rod ``L``
20-80 mm (the fuselage's length); ``mechanism.toml``'s 20/18/45 mm lie inside."""


class MotorLimits(NamedTuple):
    """The current [A], rotor speed [rad/s] and electrical power [W] the mechanism OCP holds each motor to."""

    current_A: float
    rotor_speed_rad_s: float
    electrical_power_W: float


@dataclass(frozen=True)
class MechanismSettings:
    """The drive, its motors, the crank modes and the configuration margins (see the module docstring)."""

    drive: WingDrive = field(default_factory=WingDrive.from_config)
    motor: BrushlessMotor = field(default_factory=BrushlessMotor.from_config)
    front_crank: str = "revolving"
    rear_crank: str = "revolving"
    min_motor_jacobian: float = 0.05   # 1 + J_phi >= this
    max_lever_sine: float = 0.98       # |sin theta| <= this (theta within +-78.5 deg)
    limit_margin: float = 0.02         # the OCP holds current, speed and power this fraction below the limits
                                       # (what the checked points cannot see); re-simulation checks the limits
    motor_source: str = "embedded motor.toml"   # where ``motor`` came from (its name or file), for the record
    gear_ratio_bounds: dict[str, tuple[float, float]] | None = None   # front/rear; default: the motor's range
    linkage_bounds: dict[str, dict[str, tuple[float, float]]] | None = None   # front/rear -> a_m/b_m/L_m; None:
                                                                              # the drive's lengths, fixed
    min_closure: float = 0.05          # sqrt_arg / L^2 >= this where the lengths are free

    def __post_init__(self) -> None:
        for name in ("front_crank", "rear_crank"):
            if getattr(self, name) not in CRANK_MODES:
                raise UserInputError(f"{name}={getattr(self, name)!r} must be one of {', '.join(CRANK_MODES)}")
        if not 0 < self.min_motor_jacobian < 1:
            raise UserInputError(f"min_motor_jacobian={self.min_motor_jacobian} must lie in (0, 1)")
        if not 0 < self.max_lever_sine < 1:
            raise UserInputError(f"max_lever_sine={self.max_lever_sine} must lie in (0, 1)")
        if not 0 <= self.limit_margin < 0.5:
            raise UserInputError(f"limit_margin={self.limit_margin} must lie in [0, 0.5)")
        for name, (low, high) in (self.gear_ratio_bounds or {}).items():
            if name not in ("front", "rear") or not 1.0 <= low <= high:
                raise UserInputError(f"gear_ratio_bounds[{name!r}]=({low}, {high}) must name front or rear and "
                                     "satisfy 1 <= lower <= upper")
        for name, bounds in (self.linkage_bounds or {}).items():
            if name not in ("front", "rear") or set(bounds) != set(LINKAGE_KEYS) \
                    or not all(0.0 < low <= high <= 0.5 for low, high in bounds.values()):
                raise UserInputError(f"linkage_bounds[{name!r}]={bounds!r} must name front or rear and give a_m, b_m "
                                     "and L_m as (lower, upper) with 0 < lower <= upper <= 0.5 m")
        if self.linkage_bounds is not None and set(self.linkage_bounds) != {"front", "rear"}:
            raise UserInputError("linkage_bounds must give both mechanisms, front and rear")
        if not 0 < self.min_closure < 1:
            raise UserInputError(f"min_closure={self.min_closure} must lie in (0, 1)")

    def gear_ratio_range(self, name: str) -> tuple[float, float]:
        """The gear ratios mechanism ``name`` may have: ``gear_ratio_bounds`` or the motor's range."""
        return (self.gear_ratio_bounds or {}).get(name, self.motor.gear_ratio_range)

    @property
    def free_linkage(self) -> bool:
        """Whether the linkage lengths are design variables."""
        return self.linkage_bounds is not None

    def limits(self) -> MotorLimits:
        """What the OCP holds each motor to: its ratings less :attr:`limit_margin`."""
        keep = 1.0 - self.limit_margin
        return MotorLimits(current_A=keep * self.motor.max_current_A,
                           rotor_speed_rad_s=keep * self.motor.max_motor_speed_rad_s,
                           electrical_power_W=keep * self.motor.max_electrical_power_W)
