"""The flight problem: two objectives from a ten-second flight, infeasible when the flight diverges or the
mechanism cannot produce the wingbeat.

* objective 1: ``horizontality_m`` (RMS distance from the level path at the target speed);
* objective 2: ``specific_power_W_per_kg``, the energy-corrected mean mechanical power per kg of total mass:
  ``(integral of sum |tau qdot| - (E_end - E_start)) / duration / mass`` with ``E`` the vehicle's kinetic +
  potential energy (body, tail, both wings).  A flight that ends lower or slower than it started borrowed
  that energy from gravity or its own momentum and pays it back here; without the correction a member 1 m
  off level banks a few W/kg, so it is not comparable with the OCP's strictly periodic level power.  The
  uncorrected mean power is kept as the extra column ``uncorrected_specific_power_W_per_kg`` and the
  correction as ``energy_rate_W_per_kg`` (the energy's mean rate of change per kg);
* violation: ``1 + (duration - t_diverged)/duration`` for a diverged flight (the earlier, the worse);
  with the mechanism check on, plus by how many radians the front (dihedral) or rear (dihedral + shoulder
  incidence / bevel ratio) mechanism's flapping angle exceeds its reach, and 1 if the rear angle does not pass
  through zero (a revolving crank cannot make it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robur_opt.ga.genome import flight_genome_bounds
from robur_opt.ga.problem import Evaluation
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.vehicle import load_vehicle_config
from robur_opt.models.wing_drive import WingDrive
from robur_opt.models.wingbeat import GENE_NAMES, sample_joint_motion
from robur_opt.simulation.flight import FlightSimulator

OBJECTIVE_NAMES = ("horizontality_m", "specific_power_W_per_kg")


def mechanism_violation(genes: np.ndarray, drive: WingDrive, samples: int = 64) -> np.ndarray:
    """Violation [rad] of the linkage reach (0 when both mechanisms can make the wingbeat)."""
    violation = np.zeros(len(genes))
    for i, row in enumerate(np.atleast_2d(genes)):
        t = np.arange(samples) / (samples * row[2])
        q, _, _ = sample_joint_motion(t, row)
        theta_front, theta_rear = drive.mechanism_angles(q[0], q[1])
        excess = max(0.0, np.max(np.abs(theta_front)) - drive.front.max_amplitude())
        excess += max(0.0, np.max(np.abs(theta_rear)) - drive.rear.max_amplitude())
        crosses_zero = np.max(theta_rear) > 0 > np.min(theta_rear)
        violation[i] = excess + (0.0 if crosses_zero else 1.0)
    return violation


class FlightProblem:
    """Batch evaluation of sinusoidal wingbeats at one target speed."""

    objective_names = OBJECTIVE_NAMES
    variable_names = GENE_NAMES
    n_obj = 2

    def __init__(self, spec: "FlightProblemSpec") -> None:
        self.spec = spec
        self.config = load_vehicle_config(spec.config_path, dict(spec.overrides))
        self.model = FlightModel(self.config)
        self.simulator = FlightSimulator(self.model, threads=spec.threads)
        self.lower, self.upper = flight_genome_bounds(self.config, spec.folding)
        self.n_var = len(GENE_NAMES)
        self.drive = WingDrive.from_config() if spec.mechanism_check else None

    def evaluate(self, X: np.ndarray) -> Evaluation:
        X = np.clip(np.atleast_2d(X), self.lower, self.upper)
        result, _ = self.simulator.run(X, self.spec.speed_m_s)
        duration = self.simulator.duration
        violation = np.where(result.diverged, 1.0 + (duration - np.nan_to_num(result.divergence_time_s)) / duration, 0.0)
        if self.drive is not None:
            violation = violation + mechanism_violation(X, self.drive)
        F = np.column_stack([result.horizontality_m, result.energy_corrected_specific_power_W_per_kg])
        F = np.where(violation[:, None] > 0, np.nan, F)
        extra = {
            "mean_power_W": result.mean_power_W, "aero_power_W": result.aero_power_W,
            "positive_power_W": result.positive_power_W, "total_mass_kg": result.total_mass_kg,
            "diverged": result.diverged.astype(float),
            "uncorrected_specific_power_W_per_kg": result.specific_power_W_per_kg,
            "energy_rate_W_per_kg": result.energy_change_J / duration / result.total_mass_kg,
            "raw_horizontality_m": result.horizontality_m,
            "raw_specific_power_W_per_kg": result.energy_corrected_specific_power_W_per_kg,
        }
        return Evaluation(F=F, violation=violation, extra=extra)


@dataclass(frozen=True)
class FlightProblemSpec:
    """Picklable recipe of a :class:`FlightProblem` (built inside each worker).

    Attributes
    ----------
    speed_m_s: target speed.
    folding: False pins the wrist sweep at zero.
    mechanism_check: also require the linkage to reach the wingbeat.
    config_path: vehicle TOML (None: embedded default).
    overrides: ``(("section.key", value), ...)`` applied to the config.
    threads: threads of the simulator's population map inside one worker.
    """

    speed_m_s: float
    folding: bool = True
    mechanism_check: bool = False
    config_path: str | None = None
    overrides: tuple[tuple[str, object], ...] = ()
    threads: int = 1

    def build(self) -> FlightProblem:
        return FlightProblem(self)
