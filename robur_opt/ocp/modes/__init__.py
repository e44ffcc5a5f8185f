"""The periodic OCP's modes, one small class each (see :mod:`robur_opt.ocp.modes.base` for what a mode
declares): :class:`FreeJoints` (the default), :class:`SinusoidalJoints`, :class:`WindTunnel` and
:class:`MechanismDrive` (dihedral and shoulder incidence made by the linkage and motors)."""

from __future__ import annotations

from robur_opt.models.dynamics import FlightModel
from robur_opt.ocp.flight_settings import FlightOCPSettings, Seed
from robur_opt.ocp.modes.base import FlightMode
from robur_opt.ocp.modes.free_joints import FreeJoints
from robur_opt.ocp.modes.mechanism import MechanismDrive
from robur_opt.ocp.modes.sinusoidal_joints import SinusoidalJoints
from robur_opt.ocp.modes.wind_tunnel import WindTunnel

__all__ = ["FlightMode", "FreeJoints", "MechanismDrive", "SinusoidalJoints", "WindTunnel", "mode_for"]


def mode_for(model: FlightModel, settings: FlightOCPSettings, seed: Seed) -> FlightMode:
    """The mode the settings name: the wind tunnel, sinusoidal joints or (default) free joints."""
    if settings.wind_tunnel:
        return WindTunnel(model, settings, seed)
    if settings.sinusoidal_joints:
        return SinusoidalJoints(model, settings, seed)
    return FreeJoints(model, settings, seed)
