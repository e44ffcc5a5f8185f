"""Brushless motor with gearbox: what a required output torque and speed cost in current and power.

With gear ratio ``n`` and efficiency ``eta`` (output angle ``u``, motor angle ``n u``)::

    tau_motor = tau_out / (n eta) + J_rotor n u_ddot     when the motor drives (tau_out u_dot >= 0)
              = tau_out eta / n  + J_rotor n u_ddot      when the load back-drives it
    current   = tau_motor / Kt
    P_elec    = R current^2 + Kt current (n u_dot)       (copper loss + mechanical power at the rotor)

Negative ``P_elec`` is regeneration; with no storage on board it is reported but counted as zero in the
"no regeneration" mean.  Limits: current, output speed and electrical power.  Parameters from
``robur_opt/data/motor.toml``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.config_schema import MOTOR_SCHEMA, check, parse_toml, read_text
from robur_opt.errors import UserInputError


@dataclass(frozen=True)
class BrushlessMotor:
    """Motor and gearbox constants (SI units)."""

    torque_constant_N_m_per_A: float
    winding_resistance_ohm: float
    gear_ratio: float
    gear_efficiency: float
    rotor_inertia_kg_m2: float
    max_current_A: float
    max_output_speed_rad_s: float
    max_electrical_power_W: float

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value > 0):
                raise UserInputError(f"motor {name}={value!r} must be finite and > 0")
        if self.gear_efficiency > 1:
            raise UserInputError(f"motor gear_efficiency={self.gear_efficiency} must lie in (0, 1]")

    @classmethod
    def from_config(cls, path: str | Path | None = None) -> "BrushlessMotor":
        """The motor of a TOML file (the embedded ``motor.toml`` when ``path`` is None), checked against
        :data:`robur_opt.config_schema.MOTOR_SCHEMA` (an error names the file and the key)."""
        if path is None:
            text, source = resources.files("robur_opt.data").joinpath("motor.toml").read_text(), "embedded motor.toml"
        else:
            text, source = read_text(path, "motor file"), str(path)
        return cls(**check(parse_toml(text, source), MOTOR_SCHEMA, source))

    def operating_point(self, output_torque: Any, output_speed: Any, output_acceleration: Any) -> dict[str, np.ndarray]:
        """Motor torque, current and electrical power for output torque [N m], speed [rad/s], accel [rad/s^2]."""
        tau = np.asarray(output_torque, float)
        speed = np.asarray(output_speed, float)
        acc = np.asarray(output_acceleration, float)
        n, eta = self.gear_ratio, self.gear_efficiency
        driving = tau * speed >= 0
        motor_torque = np.where(driving, tau / (n * eta), tau * eta / n) + self.rotor_inertia_kg_m2 * n * acc
        current = motor_torque / self.torque_constant_N_m_per_A
        power = self.winding_resistance_ohm * current**2 + self.torque_constant_N_m_per_A * current * n * speed
        return {"motor_torque_N_m": motor_torque, "current_A": current, "electrical_power_W": power,
                "copper_loss_W": self.winding_resistance_ohm * current**2}
