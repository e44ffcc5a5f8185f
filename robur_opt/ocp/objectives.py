"""What a periodic wingbeat minimises, declared by the problem (``FlightOCPSettings.objective``).

* ``mean_power`` (the default): the mode's power over the beat, the joints' mechanical power
  ``2 sum_j |tau_j qdot_j|`` in free flight, the sinusoid and the wind tunnel; with the mechanism in the
  loop the four motors' electrical power without regeneration plus the wrist joints' mechanical power.
* ``mean_mechanical_power``: the mechanical power the actuators deliver, with no regeneration: the joints'
  (the same as ``mean_power`` where the joints are driven directly), with the mechanism in the loop the four
  motors' output power ``sum o+`` plus the wrist joints', plus :data:`TIE_BREAK_POWER_WEIGHT` times the
  electrical power.
* ``peak_motor_current``: the largest motor current over the beat [A] (the mechanism in the loop): a global
  variable ``i_peak`` with ``|i_k| <= i_peak`` at the collocation points and between them, plus
  :data:`PEAK_CURRENT_POWER_WEIGHT_A_PER_W` times the mean power, which breaks the ties (many motions share
  one peak) without moving the peak noticeably.

Each adds the acceleration regularisation ``rho mean(sum qddot^2)`` (reported as ``regularisation_W``).  An
objective is linear in the decision variables (the lifted integrals' means and the global variables), as
the transcription requires.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from robur_opt.errors import UserInputError

if TYPE_CHECKING:
    from robur_opt.ocp.modes.base import FlightMode
    from robur_opt.ocp.structured_nlp import TranscribedProblem

PEAK_CURRENT = "peak_current_A"   # the global variable of the peak-current objective
PEAK_CURRENT_POWER_WEIGHT_A_PER_W = 1e-3
TIE_BREAK_POWER_WEIGHT = 1e-3
"""The weight of the mode's own power (the motors' electrical power) in an objective that is not it: it keeps
the power splits complementary, so that the reported power is the power (with no weight, ``e+`` and ``e-``
could both grow: the mechanical optimum's record said 144 W/kg where its re-simulation gave 22)."""


@dataclass(frozen=True)
class Objective:
    """An objective: its ``name``, what it needs of the mode (``needs``: a point quantity the mode must
    offer, e.g. ``current``) and the unit of its value."""

    name: str
    unit: str
    needs: str | None = None

    def check(self, mode: FlightMode) -> None:
        """Refuse a mode that cannot give what this objective needs."""
        if self.needs is not None and self.needs not in mode.objective_quantities:
            raise UserInputError(f"objective={self.name!r} needs the motors' {self.needs} (the mechanism in the "
                                 f"loop: --mechanism); the {mode.record_mode} mode has none")

    def description(self, mode: FlightMode) -> str:
        if self.name == "peak_motor_current":
            return (f"the largest motor current over the beat [A], plus {PEAK_CURRENT_POWER_WEIGHT_A_PER_W:g} A/W "
                    "times the mean electrical power (ties); plus rho mean(sum qddot^2)")
        if self.name == "mean_mechanical_power" and "output_power" in mode.objective_quantities:
            return ("mean mechanical power the actuators deliver without regeneration: the four motors' output "
                    f"power (sum o+) plus 2 sum |tau qdot| of the wrist joints, plus {TIE_BREAK_POWER_WEIGHT:g} times "
                    "the mean electrical power (ties); plus rho mean(sum qddot^2) reported as regularisation_W")
        return mode.objective_description

    def global_variables(self, mode: FlightMode) -> dict[str, tuple[Any, Any, np.ndarray, Any]]:
        """Global variables the objective adds after the mode's own (``lower, upper, guess, scale``)."""
        if self.name != "peak_motor_current":
            return {}
        limit = mode.mechanism.limits().current_A
        return {PEAK_CURRENT: (0.0, limit, np.array([limit]), limit)}

    def n_integrands(self, mode: FlightMode) -> int:
        """How many integrands the objective adds after the mode's own."""
        return int(self.name == "mean_mechanical_power" and "output_power" in mode.objective_quantities)

    def point_integrands(self, mode: FlightMode, quantities: dict[str, Any]) -> list[Any]:
        """Integrands the objective adds after the mode's own (of the point's named ``quantities``)."""
        if self.n_integrands(mode):
            return [quantities["output_power"] + quantities["wrist_power"]]
        return []

    def point_rows(self, quantities: dict[str, Any], peak: Any) -> dict[str, tuple[Any, Any, Any, Any]]:
        """Path rows the objective adds: each motor's current within the peak (``peak``: the global
        variable's symbol, None when the objective has none)."""
        if self.name != "peak_motor_current":
            return {}
        current = quantities["current"]
        return {"current within its peak": (ca.vertcat(current - peak, -current - peak), -np.inf, 0.0,
                                            quantities["current_scale"])}

    def expression(self, means: Any, problem: TranscribedProblem, n_mode_integrands: int) -> Any:
        """The objective from the cycle means (the mode's integrands first: power, regularisation, ...; then
        this objective's own, from ``n_mode_integrands``) and the problem's global variables."""
        power, regularisation = means[0], means[1]
        if self.name == "peak_motor_current":
            return problem.physical(PEAK_CURRENT)[0] + PEAK_CURRENT_POWER_WEIGHT_A_PER_W * power + regularisation
        if self.name == "mean_mechanical_power" and means.shape[0] > n_mode_integrands:   # the mechanism's
            return means[n_mode_integrands] + TIE_BREAK_POWER_WEIGHT * power + regularisation
        return power + regularisation


OBJECTIVES = {objective.name: objective for objective in (
    Objective("mean_power", "W"),
    Objective("mean_mechanical_power", "W"),
    Objective("peak_motor_current", "A", needs="current"),
)}
"""The objectives a problem may declare, by name."""


def objective_named(name: str) -> Objective:
    """The objective called ``name`` (one line naming the choices otherwise)."""
    if name not in OBJECTIVES:
        raise UserInputError(f"objective={name!r} must be one of {', '.join(OBJECTIVES)}")
    return OBJECTIVES[name]
