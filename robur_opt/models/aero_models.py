"""The flight model's aerodynamic slot: what turns each wing strip's local flow into its force, with the
internal states the model carries (possibly none).

:class:`robur_opt.models.dynamics.FlightModel` computes, for every strip of the wing, the quasi-steady
force and flow (:func:`robur_opt.models.strip_aero.strip_force`) and hands it, with the strip's own states,
to the aerodynamic model, which returns the force it applies and the rates of its states.  The simulator,
the GA, every OCP mode (periodicity on the states), decoding, verification and the records carry the
states by their count and names only.  Two models:

* :class:`QuasiSteadyStrips` (the default): the quasi-steady force itself; no states.
* :class:`LaggedStrips`: each strip's bound circulation ``Gamma`` follows its quasi-steady value
  ``Gamma_qs = V c Cl / 2`` through a first-order lag, ``dGamma/dt = (Gamma_qs - Gamma) / tau``, and the lift
  is ``rho Gamma`` times the in-plane relative wind (Kutta-Joukowski), perpendicular to it: passive, like the
  quasi-steady lift, and equal to it as ``tau -> 0``.  Drag stays quasi-steady.  One state per strip of one
  wing (the mirror wing's are equal by symmetry); the tail stays quasi-steady.  ``tau`` is a named parameter
  (``aerodynamics.circulation_lag_s``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from robur_opt.models.parameters import Parameter
from robur_opt.models.strip_aero import StripAir, StripForce


@dataclass(frozen=True)
class StripFlow:
    """One wing strip as the aerodynamic model sees it: its quasi-steady force and flow, its chord and
    normal axes (world), chord ``c`` and width ``ds`` [m]."""

    quasi_steady: StripForce
    chord_axis: Any
    normal_axis: Any
    chord: Any
    width: Any


class QuasiSteadyStrips:
    """Every strip's force from the polar at its instantaneous angle of attack (no internal states)."""

    name = "quasi_steady_strips"
    parameters: tuple[Parameter, ...] = ()

    def parameter_config(self) -> dict[str, dict[str, float]]:
        """The values of :attr:`parameters`, as a config."""
        return {}

    def states_per_strip(self) -> int:
        return 0

    def strip(self, flow: StripFlow, state: Any, air: StripAir, constants: dict[str, Any]) -> tuple[Any, Any]:
        """The force the strip applies and its states' rates (``state``: its own; ``constants``: the config
        the expressions are written on, its named parameters symbols)."""
        return flow.quasi_steady.force, ca.SX(0, 1)

    def equilibrium(self, flow: StripFlow) -> Any:
        """The strip's states where they rest in a steady flow (the initial state and the guess)."""
        return ca.SX(0, 1)


@dataclass(frozen=True)
class LaggedStrips(QuasiSteadyStrips):
    """Bound circulation lagging its quasi-steady value by ``time_constant_s`` (see the module docstring)."""

    time_constant_s: float = 0.01
    name = "lagged_strips"
    parameters = (Parameter("aerodynamics", "circulation_lag_s", "s"),)

    def __post_init__(self) -> None:
        if not self.time_constant_s > 0:
            raise ValueError(f"LaggedStrips time_constant_s={self.time_constant_s!r} must be > 0 s")

    def parameter_config(self) -> dict[str, dict[str, float]]:
        return {"aerodynamics": {"circulation_lag_s": float(self.time_constant_s)}}

    def states_per_strip(self) -> int:
        return 1

    def strip(self, flow: StripFlow, state: Any, air: StripAir, constants: dict[str, Any]) -> tuple[Any, Any]:
        qs = flow.quasi_steady
        circulation_qs = self.equilibrium(flow)
        lift_direction = qs.w_n * flow.chord_axis - qs.w_c * flow.normal_axis   # in-plane wind, turned 90 deg
        force = qs.force + air.density * flow.width * (state[0] - circulation_qs) * lift_direction
        return force, (circulation_qs - state[0]) / constants["aerodynamics"]["circulation_lag_s"]

    def equilibrium(self, flow: StripFlow) -> Any:
        return 0.5 * flow.quasi_steady.speed * flow.chord * flow.quasi_steady.cl


AERODYNAMIC_MODELS = {model.name: model for model in (QuasiSteadyStrips, LaggedStrips)}
"""The aerodynamic models by name."""
