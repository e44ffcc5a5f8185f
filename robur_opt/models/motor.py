"""Brushless motor with gearbox: what a required output torque and speed cost in current and power.

With gear ratio ``n`` and efficiency ``eta`` (output angle ``u``, motor angle ``n u``)::

    tau_motor = tau_out / (n eta) + J_rotor n u_ddot     when the motor drives (tau_out u_dot >= 0)
              = tau_out eta / n  + J_rotor n u_ddot      when the load back-drives it
    current   = tau_motor / Kt
    P_elec    = R current^2 + Kt current (n u_dot)       (copper loss + mechanical power at the rotor)

Negative ``P_elec`` is regeneration; with no storage on board it is reported but counted as zero in the
"no regeneration" mean.  Limits: current, rotor speed (the output speed limit is ``max_motor_speed / n``)
and electrical power.  ``gear_ratio`` is the ratio fitted; ``gear_ratio_range`` what the mechanism-in-the-loop
OCP may choose (:meth:`with_gear_ratio` gives the same motor behind another gearhead).  Parameters from
``robur_opt/data/motor.toml``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.config_schema import MOTOR_SCHEMA, check, parse_toml, read_text
from robur_opt.errors import ConfigError, UserInputError


@dataclass(frozen=True)
class BrushlessMotor:
    """Motor and gearbox constants (SI units)."""

    torque_constant_N_m_per_A: float
    winding_resistance_ohm: float
    gear_ratio: float
    gear_ratio_range: tuple[float, float]
    gear_efficiency: float
    rotor_inertia_kg_m2: float
    max_current_A: float
    max_motor_speed_rad_s: float
    max_electrical_power_W: float
    mass_kg: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "gear_ratio_range", tuple(float(v) for v in self.gear_ratio_range))
        for name, value in vars(self).items():
            for item in (value if isinstance(value, tuple) else (value,)):
                if not (math.isfinite(item) and item > 0):
                    raise UserInputError(f"motor {name}={value!r} must be finite and > 0")
        if self.gear_efficiency > 1:
            raise UserInputError(f"motor gear_efficiency={self.gear_efficiency} must lie in (0, 1]")
        low, high = self.gear_ratio_range
        if not low <= high:
            raise UserInputError(f"motor gear_ratio_range={list(self.gear_ratio_range)} must be [lower, upper] "
                                 "with lower <= upper")

    @property
    def max_output_speed_rad_s(self) -> float:
        """Output speed limit [rad/s]: the rotor's limit through the gearbox."""
        return self.max_motor_speed_rad_s / self.gear_ratio

    @property
    def gear_ratio_fixed(self) -> bool:
        """True when the range pins the ratio."""
        return self.gear_ratio_range[0] == self.gear_ratio_range[1]

    def with_gear_ratio(self, gear_ratio: float) -> "BrushlessMotor":
        """The same motor behind a gearhead of ratio ``gear_ratio`` (pinned: its range is that value)."""
        return dataclasses.replace(self, gear_ratio=float(gear_ratio), gear_ratio_range=(float(gear_ratio),) * 2)

    def as_dict(self) -> dict[str, Any]:
        """The constants as JSON-ready values (the range as a list)."""
        return {name: list(value) if isinstance(value, tuple) else value for name, value in vars(self).items()}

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


@dataclass(frozen=True)
class CatalogueEntry:
    """A named motor of the catalogue."""

    name: str
    motor: BrushlessMotor


def motor_catalogue(path: str | Path | None = None) -> list[CatalogueEntry]:
    """The motor catalogue (the embedded ``motor_catalogue.toml`` when ``path`` is None): its ``[[motor]]``
    entries, each a ``name`` and the keys of ``motor.toml`` (checked against
    :data:`robur_opt.config_schema.MOTOR_SCHEMA`, an error naming the entry and key), in order of mass."""
    if path is None:
        text = resources.files("robur_opt.data").joinpath("motor_catalogue.toml").read_text()
        source = "embedded motor_catalogue.toml"
    else:
        text, source = read_text(path, "motor catalogue"), str(path)
    entries = parse_toml(text, source).get("motor")
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise ConfigError(f"{source}: must hold one or more [[motor]] tables")
    catalogue, names = [], set()
    for k, entry in enumerate(entries):
        entry = dict(entry)
        name = entry.pop("name", None)
        if not isinstance(name, str) or not name.strip() or name in names:
            raise ConfigError(f"{source}: motor[{k}].name must be a unique, non-empty string")
        names.add(name)
        catalogue.append(CatalogueEntry(name, BrushlessMotor(**check(entry, MOTOR_SCHEMA, f"{source}: motor {name!r}"))))
    return sorted(catalogue, key=lambda e: e.motor.mass_kg)
