"""Vehicle configuration: one TOML file (``robur_opt/data/vehicle.toml``) with units and sources.

:func:`load_vehicle_config` reads it (or a user's file), applies ``section.key=value`` overrides and checks
every value against its allowed range, naming the parameter on failure.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

DEFAULT_VEHICLE_CONFIG = "vehicle.toml"

_RANGES: dict[tuple[str, str], tuple[float, float]] = {
    ("environment", "air_density_kg_m3"): (0.1, 2.0),
    ("environment", "kinematic_viscosity_m2_s"): (1e-6, 1e-4),
    ("environment", "gravity_m_s2"): (0.0, 30.0),
    ("body", "mass_kg"): (0.01, 10.0),
    ("body", "pitch_inertia_kg_m2"): (1e-6, 1.0),
    ("body", "frontal_area_m2"): (0.0, 0.1),
    ("body", "drag_coefficient"): (0.0, 2.0),
    ("wing", "twist_axis_chord_fraction"): (0.0, 1.0),
    ("wing", "areal_mass_coefficient_kg_m3"): (0.0, 20.0),
    ("wing", "oswald_efficiency"): (0.3, 1.0),
    ("wing", "strips_per_panel"): (5, 50),
    ("tail", "area_ratio"): (0.0, 2.0),
    ("tail", "lever_arm_m"): (0.0, 2.0),
    ("tail", "aspect_ratio"): (0.5, 20.0),
    ("tail", "incidence_rad"): (-0.5, 0.5),
    ("tail", "strips"): (1, 50),
    ("tail", "areal_mass_coefficient_kg_m3"): (0.0, 20.0),
    ("flight", "speed_m_s"): (0.5, 40.0),
    ("flight", "duration_s"): (0.01, 600.0),
    ("flight", "max_time_step_s"): (1e-5, 0.01),
    ("flight", "steps_per_wingbeat"): (10, 10000),
    ("flight", "initial_pitch_rad"): (-1.0, 1.0),
    ("ocp", "joint_rate_limit_rad_s"): (1.0, 10000.0),
    ("ocp", "acceleration_regularisation_W_s4"): (0.0, 1.0),
}


class ConfigError(ValueError):
    """A configuration value is missing or out of its allowed range."""


def _check(config: dict[str, Any]) -> None:
    for (section, key), (low, high) in _RANGES.items():
        try:
            value = config[section][key]
        except KeyError as error:
            raise ConfigError(f"vehicle config: missing {section}.{key}") from error
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (low <= value <= high):
            raise ConfigError(f"vehicle config: {section}.{key}={value!r} must lie in [{low:g}, {high:g}]")
    for name, bounds in config["genome"].items():
        if len(bounds) != 2 or not (math.isfinite(bounds[0]) and math.isfinite(bounds[1]) and bounds[0] <= bounds[1]):
            raise ConfigError(f"vehicle config: genome.{name}={bounds!r} must be [lower, upper] with lower <= upper")


def _coerce(text: str) -> Any:
    if text.strip().startswith("["):
        try:
            values = json.loads(text)
        except json.JSONDecodeError as error:
            raise ConfigError(f"override value {text!r} is not a JSON list of numbers") from error
        if not all(isinstance(v, (int, float)) for v in values):
            raise ConfigError(f"override value {text!r} must list numbers")
        return [float(v) for v in values]
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError as error:
        raise ConfigError(f"override value {text!r} is not a number or a boolean") from error


def load_vehicle_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The vehicle config as a nested dict; ``overrides`` maps ``"section.key"`` to a value (or its text)."""
    if path is None:
        text = resources.files("robur_opt.data").joinpath(DEFAULT_VEHICLE_CONFIG).read_text()
    else:
        text = Path(path).read_text()
    config = copy.deepcopy(tomllib.loads(text))
    for dotted, value in (overrides or {}).items():
        section, _, key = dotted.partition(".")
        if section not in config or key not in config[section]:
            raise ConfigError(f"override {dotted!r}: no such vehicle config entry (sections: {', '.join(config)})")
        config[section][key] = _coerce(value) if isinstance(value, str) else value
    _check(config)
    return config


@dataclass(frozen=True)
class WingGeometry:
    """Planform of one rectangular wing from the total area ``S`` (both wings) and aspect ratio ``AR``.

    Works on floats and on CasADi symbols alike: ``semispan = sqrt(AR S)/2``, ``chord = S / (2 semispan)``,
    ``panel_span = semispan / 2`` (the wrist at mid-span).
    """

    wing_area: Any
    aspect_ratio: Any

    @property
    def semispan(self) -> Any:
        return (self.aspect_ratio * self.wing_area) ** 0.5 / 2.0

    @property
    def chord(self) -> Any:
        return self.wing_area / (2.0 * self.semispan)

    @property
    def panel_span(self) -> Any:
        return self.semispan / 2.0


def wing_mass(config: dict[str, Any], wing_area: Any) -> Any:
    """Mass of one wing [kg]: ``k (S/2)^1.5`` (isometric scaling, ``k`` from the config)."""
    return config["wing"]["areal_mass_coefficient_kg_m3"] * (wing_area / 2.0) ** 1.5


def tail_area(config: dict[str, Any], wing_area: Any) -> Any:
    """Horizontal tail area [m^2]: ``area_ratio * S``."""
    return config["tail"]["area_ratio"] * wing_area


def tail_mass(config: dict[str, Any], wing_area: Any) -> Any:
    """Tail mass [kg]: ``k_t (S_t)^1.5``."""
    return config["tail"]["areal_mass_coefficient_kg_m3"] * tail_area(config, wing_area) ** 1.5


def total_mass(config: dict[str, Any], wing_area: Any) -> Any:
    """Body + tail + both wings [kg]."""
    return config["body"]["mass_kg"] + tail_mass(config, wing_area) + 2.0 * wing_mass(config, wing_area)
