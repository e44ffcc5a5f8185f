"""What a mechanism-in-the-loop solution reports: its limit margins (the one feasibility check, along the
re-simulated motion and along the decoded series the export samples), what binds, and its record entries.

Functions of the mode (a :class:`robur_opt.ocp.modes.mechanism.MechanismDrive`), a solved beat's decoded
values (a :class:`robur_opt.ocp.beat.CollocatedBeat`) and its dense series.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from robur_opt.models.drive_model import DRIVE_COORDINATES, MOTOR_LABELS
from robur_opt.models.dynamics import N_BODY
from robur_opt.models.power import power_series
from robur_opt.ocp.beat import CollocatedBeat
from robur_opt.ocp.linkage_design import linkage_bounds, rod_condition_binding
from robur_opt.ocp.mechanism_settings import LINKAGE_KEYS

if TYPE_CHECKING:   # the mode imports this module
    from robur_opt.ocp.modes.mechanism import MechanismDrive


def limit_margins(mode: MechanismDrive, beat: CollocatedBeat, s: np.ndarray, Qd: np.ndarray, tau: np.ndarray
                  ) -> dict[str, Any]:
    """The feasibility check of the beat's drive motion at normalised times ``s`` under one-wing torques
    ``tau`` (rates ``Qd`` for the wing power), summarised as ratios to the limits and margins."""
    report = mode.drive_feasibility(beat, s, tau).report
    motors, mechanisms = report["motors"].values(), report["mechanisms"].values()
    return {
        "max_current_to_limit": max(m["current"]["worst"] / m["current"]["limit"] for m in motors),
        "max_speed_to_limit": max(m["speed"]["worst"] / m["speed"]["limit"] for m in motors),
        "max_electrical_power_to_limit": max(m["electrical_power"]["worst"] / m["electrical_power"]["limit"]
                                             for m in motors),
        "min_motor_jacobian": min(m["min_motor_jacobian_margin"]["margin"] for m in mechanisms),
        "max_lever_sine": 1.0 - min(m["min_lever_margin"]["margin"] for m in mechanisms),
        "mean_electrical_power_no_regeneration_W": report["mean_electrical_power_no_regeneration_W"],
        "mean_wing_mechanical_power_W": float(np.mean(power_series(tau, tau, Qd[:, N_BODY:])["abs"])),
        "feasible": report["feasible"], "binding_limits": report["binding_limits"],
    }


def dense_margins(mode: MechanismDrive, beat: CollocatedBeat, dense: dict[str, np.ndarray]) -> dict[str, Any]:
    """:func:`limit_margins` along the beat's decoded dense series (what the export samples)."""
    s = dense["t"] / beat.period_s
    return limit_margins(mode, beat, s, np.hstack([np.zeros((len(s), N_BODY)), dense["qdot"]]), dense["tau"])


def verification_limits(mode: MechanismDrive, beat: CollocatedBeat, dense: dict[str, np.ndarray], s: np.ndarray,
                        Qd: np.ndarray, tau: np.ndarray) -> dict[str, Any]:
    """The motor and linkage limits checked along the re-simulated motion and along the decoded dense series
    the export samples: both must hold (the worst of the two is reported)."""
    resimulated = limit_margins(mode, beat, s, Qd, tau)
    decoded = dense_margins(mode, beat, dense)
    margins = {key: (max if key.startswith("max_") else min)(resimulated[key], decoded[key])
               for key in resimulated if key.startswith(("max_", "min_"))}
    met = resimulated["feasible"] and decoded["feasible"]
    over = [f"{key.removeprefix('max_').removesuffix('_to_limit').replace('_', ' ')} {margins[key]:.3f} of its limit"
            for key in ("max_current_to_limit", "max_speed_to_limit", "max_electrical_power_to_limit")
            if margins[key] > 1.0]
    failed = [] if met else (over or ["a linkage configuration margin"])
    return {"motor_limits": margins | {"feasible": met}, "motor_limits_resimulated": resimulated,
            "motor_limits_met": met, "checks_passed": met, "failed_checks": failed,
            "motor_limits_definition": "the export's feasibility check (motor_drive.motor_feasibility: exact "
                                       "motor model, linkage margins) along the re-simulated motion and along "
                                       "the decoded dense series the export samples, against the motors' "
                                       f"limits (the OCP holds them {mode.mechanism.limit_margin:.0%} lower)"}


def binding_limits(mode: MechanismDrive, beat: CollocatedBeat, margins: dict[str, Any]) -> list[str]:
    """What holds the optimum: motor limits within 3 % of binding, a gear ratio at a bound of its range, and
    the configuration margins at the OCP's bounds."""
    binding = list(margins["binding_limits"])
    binding += at_bounds([f"{name} gear ratio" for name in ("front", "rear")], beat.design["gear_ratios"],
                         mode.gear_ratio_bounds(), lambda value: f"{value:g}")
    if margins["min_motor_jacobian"] <= mode.mechanism.min_motor_jacobian + 0.01:
        binding.append("parallel-singularity margin (1 + J_phi)")
    if margins["max_lever_sine"] >= mode.mechanism.max_lever_sine - 0.005:
        binding.append("lever sine")
    if mode.free_linkage:
        lengths = beat.design["linkage_lengths"]
        labels = [f"{name} {key.removesuffix('_m')}" for name in ("front", "rear") for key in LINKAGE_KEYS]
        binding += at_bounds(labels, lengths, linkage_bounds(mode.mechanism), lambda value: f"{value * 1000:g} mm")
        binding += rod_condition_binding(lengths)
    return binding


WIDENED_BY = (
    ("gear ratio at its", "the motor file's gear_ratio_range bounds it (robur_opt/data/motor.toml; a copy with a "
                          "wider range, given to solve --mechanism --motor FILE, widens it)"),
    ("current", "the motor's max_current_A (motor.toml): a stronger motor (robur-opt size finds one) or --motor FILE"),
    ("speed", "the motor's max_motor_speed_rad_s over the gear ratio (motor.toml): a faster motor or a lower ratio"),
    ("electrical_power", "the motor's max_electrical_power_W (motor.toml): a stronger motor or --motor FILE"),
    ("rod condition", "the rod condition L > sqrt(2) b of the parallel linkage (a physical limit: the linkage "
                      "jams beyond it)"),
    (" mm", "the lengths a --free-linkage design may take (mechanism_settings.DEFAULT_LINKAGE_BOUNDS)"),
    ("singularity margin", "the linkage's distance from its parallel singularity (mechanism_settings: "
                           "min_motor_jacobian)"),
    ("lever sine", "the lever's largest angle from its mid-position (mechanism_settings: max_lever_sine)"),
)
"""What sets each kind of binding limit, and what widens it (matched on the limit's text, first match)."""


def what_widens(limit: str) -> str:
    """A sentence for a user on one of :func:`binding_limits`'s entries: what sets that bound and how to widen
    it (the motor file, a stronger motor, the linkage's settings)."""
    reason = next((text for key, text in WIDENED_BY if key in limit), "a limit of the mechanism or the motors")
    return f"{limit}: {reason}"


def at_bounds(labels: list[str], values: Any, bounds: Any, describe: Any) -> list[str]:
    """``"<label> at its lower|upper bound <describe(bound)>"`` for each value within 0.1 % of a bound of its
    (lower, upper) range (a fixed value, equal bounds, is never reported)."""
    reached = []
    for label, value, (low, high) in zip(labels, np.asarray(values, float), np.asarray(bounds, float)):
        for side, bound in (("lower", low), ("upper", high)) if low < high else ():
            if abs(value - bound) <= 1e-3 * bound:
                reached.append(f"{label} at its {side} bound {describe(bound)}")
    return reached


def mechanism_record(mode: MechanismDrive, beat: CollocatedBeat, dense: dict[str, np.ndarray],
                     specific_power_W_per_kg: float) -> dict[str, Any]:
    """The ``solution.json`` entries of a mechanism-in-the-loop solve: ``drive`` (per mechanism its gear
    ratio, linkage lengths and crank mode), ``motor``, ``binding_limits``,
    ``electrical_specific_power_W_per_kg`` and the details under ``mechanism_in_the_loop``."""
    margins = dense_margins(mode, beat, dense)
    turns = mode.crank_turns()
    gear = beat.design["gear_ratios"]
    drive = mode.chosen_drive(beat)
    links = {"front": drive.front, "rear": drive.rear}
    return {
        "drive": {name: {"gear_ratio": float(gear[k]), **links[name].as_dict(), "crank_mode": mode.crank_modes[name]}
                  for k, name in enumerate(("front", "rear"))},
        "motor": mode.mechanism.motor_source,
        "binding_limits": binding_limits(mode, beat, margins),
        "electrical_specific_power_W_per_kg": specific_power_W_per_kg,
        "mechanism_in_the_loop": {
            "crank_modes": mode.crank_modes,
            "crank_turns_per_beat": {"front": float(turns[0] / (2 * math.pi)), "rear": float(turns[2] / (2 * math.pi))},
            "front": drive.front.as_dict(), "rear": drive.rear.as_dict(),
            "bevel_ratio": drive.bevel_ratio, "motor": mode.motor.as_dict(),
            "linkage_lengths_free": mode.free_linkage,
            "linkage_bounds": mode.mechanism.linkage_bounds,
            "gear_ratio_bounds": {name: list(b) for name, b in zip(("front", "rear"), mode.gear_ratio_bounds())},
            "dense_grid": margins,
            "drive_coordinates": list(DRIVE_COORDINATES), "motors": list(MOTOR_LABELS),
        }}
