"""The periodic OCP's modes, one small class each, registered by name (:mod:`robur_opt.ocp.modes.registry`;
see :mod:`robur_opt.ocp.modes.base` for what a mode declares): :class:`FreeJoints` (the default),
:class:`SinusoidalJoints`, :class:`WindTunnel` and :class:`MechanismDrive` (dihedral and shoulder incidence
made by the linkage and motors).  A new mode is one module that registers its class, imported here."""

from __future__ import annotations

from robur_opt.ocp.modes.base import FlightMode
from robur_opt.ocp.modes.free_joints import FreeJoints
from robur_opt.ocp.modes.mechanism import MechanismDrive
from robur_opt.ocp.modes.registry import mode_for, mode_named, register_mode, registered_modes
from robur_opt.ocp.modes.sinusoidal_joints import SinusoidalJoints
from robur_opt.ocp.modes.wind_tunnel import WindTunnel

__all__ = ["FlightMode", "FreeJoints", "MechanismDrive", "SinusoidalJoints", "WindTunnel", "mode_for", "mode_named",
           "register_mode", "registered_modes"]
