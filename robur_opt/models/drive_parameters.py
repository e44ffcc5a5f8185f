"""The motor's and the mechanism's constants as named parameters (see :mod:`robur_opt.models.parameters`):
what enters the drive's equations of ``motor.toml`` (torque constant, resistance, gear efficiency, rotor
inertia) and of ``mechanism.toml`` (the two linkages' lengths and the bevel ratio).

The motor's ratings (current, rotor speed, electrical power) bound the equations' values and the gear
ratios are the OCP's own variables: neither is a parameter here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.parameters import NamedParameters, Parameter
from robur_opt.models.wing_drive import WingDrive

MOTOR_PARAMETERS = (
    Parameter("motor", "torque_constant_N_m_per_A", "N m/A"),
    Parameter("motor", "winding_resistance_ohm", "ohm"),
    Parameter("motor", "gear_efficiency", "1"),
    Parameter("motor", "rotor_inertia_kg_m2", "kg m^2"),
)
LINKAGE_PARAMETERS = tuple(Parameter(side, key, "m") for side in ("front", "rear") for key in ("a_m", "b_m", "L_m"))
DRIVE_PARAMETERS = MOTOR_PARAMETERS + LINKAGE_PARAMETERS + (Parameter("bevel", "ratio", "1"),)
"""The drive's parameters, in the order of :class:`DriveConstants`' fields (lengths in
:data:`robur_opt.models.drive_model.LINKAGE_LENGTHS` order)."""


def drive_config(drive: WingDrive, motor: BrushlessMotor) -> dict[str, Any]:
    """The drive's parameters as a config (``motor``, ``front``, ``rear``, ``bevel`` sections)."""
    lengths = [float(v) for v in drive.lengths]
    return {"motor": {p.key: getattr(motor, p.key) for p in MOTOR_PARAMETERS},
            "front": dict(zip(("a_m", "b_m", "L_m"), lengths[:3])),
            "rear": dict(zip(("a_m", "b_m", "L_m"), lengths[3:])),
            "bevel": {"ratio": drive.bevel_ratio}}


def drive_parameters(drive: WingDrive, motor: BrushlessMotor) -> NamedParameters:
    """The drive's named parameters with the values of ``drive`` and ``motor``."""
    return NamedParameters(DRIVE_PARAMETERS, drive_config(drive, motor), "drive_parameters")


@dataclass(frozen=True)
class DriveConstants:
    """The drive's constants as expressions (or numbers): what :func:`robur_opt.models.drive_model.motor_loads`
    and :func:`~robur_opt.models.drive_model.drive_kinematics` take in place of the motor's and the drive's
    own numbers."""

    torque_constant_N_m_per_A: Any
    winding_resistance_ohm: Any
    gear_efficiency: Any
    rotor_inertia_kg_m2: Any
    lengths: Any
    bevel_ratio: Any

    @classmethod
    def of(cls, values: Any) -> DriveConstants:
        """From a vector in :data:`DRIVE_PARAMETERS` order (an SX symbol, or numbers)."""
        if values.shape[0] != len(DRIVE_PARAMETERS):
            raise ValueError(f"drive constants: {values.shape[0]} values, {len(DRIVE_PARAMETERS)} parameters")
        n_motor, n_lengths = len(MOTOR_PARAMETERS), len(LINKAGE_PARAMETERS)
        motor = [values[k] for k in range(n_motor)]
        return cls(*motor, lengths=ca.vertcat(*[values[n_motor + k] for k in range(n_lengths)]),
                   bevel_ratio=values[n_motor + n_lengths])
