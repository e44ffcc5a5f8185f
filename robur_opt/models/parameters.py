"""The model's constants as named parameters: every scalar of a config that enters the equations becomes a
named symbolic input of the model's CasADi Functions, so that one Function (and one compiled library)
serves every vehicle, motor and linkage, and the optimum can be differentiated with respect to any of them.

A parameter is named ``section.key`` after its place in the TOML file (``body.mass_kg``); a vector entry
gets its index (``wing.shoulder_position_m[1]``).  Structural settings (strip counts, switches) stay
Python values: they shape the expressions, they are not numbers in them.
"""

from __future__ import annotations

import copy

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Parameter:
    """One named scalar: where it is in its config (``section``, ``key``, ``index`` of a vector or None) and
    its unit."""

    section: str
    key: str
    unit: str
    index: int | None = None

    @property
    def name(self) -> str:
        return f"{self.section}.{self.key}" + ("" if self.index is None else f"[{self.index}]")

    def value(self, config: dict[str, Any]) -> float:
        raw = config[self.section][self.key]
        return float(raw if self.index is None else raw[self.index])

    def moved(self, config: dict[str, Any], value: float) -> dict[str, Any]:
        """A copy of ``config`` with this parameter at ``value`` (for re-solves and differences)."""
        moved = copy.deepcopy(config)
        if self.index is None:
            moved[self.section][self.key] = value
        else:
            entries = list(moved[self.section][self.key])
            entries[self.index] = value
            moved[self.section][self.key] = entries
        return moved


VEHICLE_PARAMETERS = (
    Parameter("environment", "air_density_kg_m3", "kg/m^3"),
    Parameter("environment", "kinematic_viscosity_m2_s", "m^2/s"),
    Parameter("environment", "gravity_m_s2", "m/s^2"),
    Parameter("body", "mass_kg", "kg"),
    Parameter("body", "pitch_inertia_kg_m2", "kg m^2"),
    Parameter("body", "frontal_area_m2", "m^2"),
    Parameter("body", "drag_coefficient", "1"),
    Parameter("wing", "shoulder_position_m", "m", 0),
    Parameter("wing", "shoulder_position_m", "m", 1),
    Parameter("wing", "shoulder_position_m", "m", 2),
    Parameter("wing", "twist_axis_chord_fraction", "1"),
    Parameter("wing", "areal_mass_coefficient_kg_m3", "kg/m^3"),
    Parameter("wing", "oswald_efficiency", "1"),
    Parameter("tail", "area_ratio", "1"),
    Parameter("tail", "lever_arm_m", "m"),
    Parameter("tail", "aspect_ratio", "1"),
    Parameter("tail", "incidence_rad", "rad"),
    Parameter("tail", "areal_mass_coefficient_kg_m3", "kg/m^3"),
    Parameter("tail", "lift_slope_per_rad", "1/rad"),
    Parameter("tail", "max_lift", "1"),
    Parameter("tail", "stall_angle_rad", "rad"),
    Parameter("tail", "stall_width_rad", "rad"),
    Parameter("tail", "profile_drag_cd0", "1"),
    Parameter("tail", "profile_drag_cd2", "1"),
    Parameter("aerodynamics", "speed_regularisation_m_s", "m/s"),
    Parameter("aerodynamics", "angle_regularisation_m_s", "m/s"),
)
"""Every scalar of ``vehicle.toml`` the flight model's equations use (the strip counts and the folding
switch shape them and stay structural)."""


class NamedParameters:
    """An ordered set of :class:`Parameter` with their values from one config and one SX symbol each (the
    vector :attr:`symbols`, the Functions' ``parameters`` input)."""

    def __init__(self, parameters: tuple[Parameter, ...], config: dict[str, Any], symbol: str = "parameters") -> None:
        names = [p.name for p in parameters]
        if len(set(names)) != len(names):
            raise ValueError(f"parameters named twice: {sorted({n for n in names if names.count(n) > 1})}")
        self.parameters = parameters
        self.values = np.array([p.value(config) for p in parameters], float)
        self.symbols = ca.SX.sym(symbol, len(parameters))
        self._index = {name: k for k, name in enumerate(names)}

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def size(self) -> int:
        return len(self.parameters)

    def __getitem__(self, name: str) -> ca.SX:
        """The symbol of the parameter ``name``."""
        return self.symbols[self._index[name]]

    def value(self, name: str) -> float:
        return float(self.values[self._index[name]])

    def symbolic_config(self, config: dict[str, Any]) -> dict[str, Any]:
        """A copy of ``config`` whose parameters are their symbols (vectors become SX column vectors): what the
        model's expressions are written on, so that each constant is an input and not a number."""
        out = {section: dict(values) if isinstance(values, dict) else values for section, values in config.items()}
        vectors: dict[tuple[str, str], list[Any]] = {}
        for parameter in self.parameters:
            symbol = self[parameter.name]
            if parameter.index is None:
                out[parameter.section][parameter.key] = symbol
            else:
                entries = vectors.setdefault((parameter.section, parameter.key),
                                             list(config[parameter.section][parameter.key]))
                entries[parameter.index] = symbol
        for (section, key), entries in vectors.items():
            out[section][key] = ca.vertcat(*entries)
        return out

    def table(self) -> list[dict[str, Any]]:
        """``name``, ``unit`` and ``value`` of every parameter, in order (for records and reports)."""
        return [{"name": p.name, "unit": p.unit, "value": float(v)} for p, v in zip(self.parameters, self.values)]
