"""What the mechanism-in-the-loop OCP is given: the drive, the motor, the crank modes, the margins it holds.

Defaults (assumed, see :mod:`robur_opt.ocp.modes.mechanism`): a margin of 0.05 to the parallel
singularity (``1 + J_phi``), the lever within +-78.5 deg, the motor limits held 2 % inside (what the checked
points cannot see; the re-simulation checks the limits themselves), each mechanism's gear ratio free within
the motor's ``gear_ratio_range`` unless ``gear_ratio_bounds`` says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from robur_opt.errors import UserInputError
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.wing_drive import WingDrive

CRANK_MODES = ("revolving", "oscillating")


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

    def gear_ratio_range(self, name: str) -> tuple[float, float]:
        """The gear ratios mechanism ``name`` may have: ``gear_ratio_bounds`` or the motor's range."""
        return (self.gear_ratio_bounds or {}).get(name, self.motor.gear_ratio_range)

    def limits(self) -> tuple[float, float, float]:
        """Current [A], rotor speed [rad/s] and electrical power [W] the OCP holds the motors to."""
        keep = 1.0 - self.limit_margin
        return (keep * self.motor.max_current_A, keep * self.motor.max_motor_speed_rad_s,
                keep * self.motor.max_electrical_power_W)
