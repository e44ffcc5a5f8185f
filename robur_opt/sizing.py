"""Drive sizing: the lightest catalogue motor (with its optimised gear ratios) that flies each speed.

For each speed, the catalogue's entries are tried in order of mass.  An entry of another mass than the
default motor (``motor.toml``, of which the vehicle's body mass holds four) changes the body mass by four
times the difference, so the wingbeat is re-optimised for that vehicle: the free-joint optimum, then the
mechanism-in-the-loop OCP from it (gear ratios chosen within the entry's range, motor limits as
constraints).  The first entry whose answer converges and verifies (limits met along the re-simulated
motion) is the one picked; heavier entries are not tried.  What ``robur-opt size`` writes:

Output contract: ``size.csv`` with ``speed_m_s, motor, gear_ratio_front, gear_ratio_rear,
electrical_specific_power_W_per_kg, feasible`` (one row per entry tried) and more columns (``picked``,
``motor_mass_kg``, ``vehicle_mass_kg``, ``status``, ``binding_limits``, the free-joint mechanical
``free_joint_specific_power_W_per_kg``); ``size.png``.
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass, field
from typing import Any, Callable

from robur_opt.runtime import run_forked
from robur_opt.models.dynamics import FlightModel, default_flight_model
from robur_opt.models.motor import BrushlessMotor, CatalogueEntry, motor_catalogue
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_run import solve_mechanism_wingbeat
from robur_opt.ocp.mechanism_settings import MechanismSettings
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solution import is_verified
from robur_opt.ocp.solver import IpoptSettings

LOG = logging.getLogger(__name__)
MOTORS_PER_VEHICLE = 4
SIZE_COLUMNS = ("speed_m_s", "motor", "gear_ratio_front", "gear_ratio_rear", "electrical_specific_power_W_per_kg",
                "feasible", "picked", "motor_mass_kg", "vehicle_mass_kg", "free_joint_specific_power_W_per_kg",
                "status", "binding_limits")


@dataclass
class SizingSettings:
    """What each tried entry is solved with: N, the crank modes tried, and IPOPT's settings (at most 300
    iterations: an entry that has not converged by then is reported as not flying, with its status)."""

    intervals: int = 12
    crank_modes: tuple[str, ...] = ("oscillating",)
    ipopt: IpoptSettings = field(default_factory=lambda: IpoptSettings(max_iter=300))


def vehicle_with_motor(config: dict[str, Any], motor: BrushlessMotor, default: BrushlessMotor) -> dict[str, Any]:
    """The vehicle config with four ``motor`` instead of four ``default`` motors (body mass changed)."""
    changed = copy.deepcopy(config)
    changed["body"]["mass_kg"] = config["body"]["mass_kg"] + MOTORS_PER_VEHICLE * (motor.mass_kg - default.mass_kg)
    if changed["body"]["mass_kg"] <= 0:
        raise ValueError(f"a body mass of {changed['body']['mass_kg']} kg")
    return changed


def size_drive(speeds: list[float], catalogue: list[CatalogueEntry] | None = None,
               settings: SizingSettings | None = None, model: FlightModel | None = None,
               progress: Callable[[str], None] = LOG.info) -> list[dict[str, Any]]:
    """The rows of ``size.csv`` (see the module docstring), speed by speed (the speeds side by side, see
    :mod:`robur_opt.runtime.forked_tasks`).

    Parameters
    ----------
    speeds: flight speeds [m/s].
    catalogue: entries to try (default: the embedded catalogue), tried lightest first.
    settings: transcription, crank modes and IPOPT settings of each solve.
    model: the flight model of the vehicle with the default motors (default: the embedded vehicle).
    progress: called with one line per solve.

    Returns
    -------
    list of dict: one row per (speed, entry tried), with the :data:`SIZE_COLUMNS`.
    """
    catalogue = catalogue if catalogue is not None else motor_catalogue()
    settings = settings or SizingSettings()
    model = model or default_flight_model()
    default = BrushlessMotor.from_config()
    vehicles: dict[str, FlightModel] = {}   # one flight model per entry, built when first needed
    entries = sorted(catalogue, key=lambda e: e.motor.mass_kg)

    def speed_rows(index: int) -> list[dict[str, Any]]:
        """The entries tried at one speed, lightest first, until one flies."""
        speed, rows = speeds[index], []
        for entry in entries:
            if entry.name not in vehicles:
                config = vehicle_with_motor(model.config, entry.motor, default)
                vehicles[entry.name] = FlightModel(config) if config != model.config else model
            row = _try(vehicles[entry.name], speed, entry, settings)
            rows.append(row)
            progress(f"{speed:g} m/s, motor {entry.name}: {row['status']}, "
                     f"{row['electrical_specific_power_W_per_kg']:.2f} W/kg electrical, feasible {row['feasible']}")
            if row["feasible"]:
                row["picked"] = True
                break
        return rows

    # the speeds are independent: side by side, one process each (the progress lines come from them)
    return [row for rows in run_forked(speed_rows, len(speeds)) for row in rows]


def _try(model: FlightModel, speed: float, entry: CatalogueEntry, settings: SizingSettings) -> dict[str, Any]:
    flight = FlightOCPSettings(speed)
    transcription = Collocation(settings.intervals, 3, "radau")
    mechanism = MechanismSettings(motor=entry.motor, motor_source=f"catalogue entry {entry.name}")
    solution, record = solve_mechanism_wingbeat(model, flight, transcription, default_seed(model, speed), mechanism,
                                                settings.ipopt, front_modes=settings.crank_modes,
                                                rear_modes=settings.crank_modes, records=False)
    feasible = is_verified(record)
    drive = record["drive"]
    return {
        "speed_m_s": speed, "motor": entry.name, "gear_ratio_front": drive["front"]["gear_ratio"],
        "gear_ratio_rear": drive["rear"]["gear_ratio"],
        "electrical_specific_power_W_per_kg": record["specific_power_W_per_kg"] if record["converged"]
        else float("nan"),
        "feasible": feasible, "picked": False, "motor_mass_kg": entry.motor.mass_kg,
        "vehicle_mass_kg": solution.total_mass_kg,
        "free_joint_specific_power_W_per_kg": record["mechanism_cost"]["free_joint_mechanical_specific_power_W_per_kg"],
        "status": record["status"] if not record["converged"] or feasible
        else f"{record['status']}, verification failed",
        "binding_limits": "; ".join(record["binding_limits"]),
    }
