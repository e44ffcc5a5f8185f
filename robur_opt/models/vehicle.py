"""Vehicle configuration: one TOML file (``robur_opt/data/vehicle.toml``) with units and sources.

:func:`load_vehicle_config` reads it (or a user's file), applies ``section.key=value`` overrides and checks
every value against :data:`robur_opt.config_schema.VEHICLE_SCHEMA` (kind, unit, allowed range of every key),
naming the file and the key on failure.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from robur_opt.config_schema import VEHICLE_SCHEMA, check, parse_toml, read_text
from robur_opt.errors import ConfigError, UserInputError

DEFAULT_VEHICLE_CONFIG = "vehicle.toml"


def _coerce(text: str) -> Any:
    if text.strip().startswith("["):
        try:
            values = json.loads(text)
        except json.JSONDecodeError as error:
            raise ConfigError(f"--set value {text!r} is not a JSON list of numbers") from error
        if not all(isinstance(v, (int, float)) for v in values):
            raise ConfigError(f"--set value {text!r} must list numbers")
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
        raise ConfigError(f"--set value {text!r} is not a number or a boolean") from error


def load_vehicle_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The vehicle config as a nested dict; ``overrides`` maps ``"section.key"`` to a value (or its text)."""
    if path is None:
        source = f"embedded {DEFAULT_VEHICLE_CONFIG}"
        text = resources.files("robur_opt.data").joinpath(DEFAULT_VEHICLE_CONFIG).read_text()
    else:
        source = str(path)
        text = read_text(path, "vehicle config")
    config = check(copy.deepcopy(parse_toml(text, source)), VEHICLE_SCHEMA, source)
    for dotted, value in (overrides or {}).items():
        section, _, key = dotted.partition(".")
        if section not in VEHICLE_SCHEMA or key not in VEHICLE_SCHEMA[section]:
            raise ConfigError(f"--set {dotted}: no such vehicle config entry (sections: "
                              f"{', '.join(VEHICLE_SCHEMA)}; keys as in {DEFAULT_VEHICLE_CONFIG})")
        choice = VEHICLE_SCHEMA[section][key].kind == "choice"   # a name (aerodynamics.model): kept as text
        config[section][key] = (value.strip() if choice else _coerce(value)) if isinstance(value, str) else value
    return check(config, VEHICLE_SCHEMA, f"{source} with --set")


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


def config_fingerprint(path: str | None) -> str:
    """SHA-256 of the vehicle config's contents ("embedded" for the default): a resumed run must use the
    same contents, wherever the file lies; an edited file is a different run."""
    if path is None:
        return "embedded"
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as error:
        raise UserInputError(f"--config {path}: cannot be read ({error.strerror})") from None
