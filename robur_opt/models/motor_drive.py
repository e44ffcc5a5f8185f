"""From a wingbeat to the four motors: angles, speeds, torques, currents, powers, and the feasibility report.

The front mechanism makes the dihedral (``theta_front = dihedral``), the rear one, through the bevel gears,
the shoulder incidence (``theta_rear = dihedral + incidence / k_g``).  The wing torques of *both* wings
(twice the one-wing torques of the flight model) load the levers by virtual work::

    T_front = tau_dihedral - k_g tau_incidence,     T_rear = k_g tau_incidence

and each lever torque reaches the motors through ``tau_i = T dtheta/du_i`` (see ``linkage.py``); rotor
inertia through the gearbox is added by :class:`robur_opt.models.motor.BrushlessMotor`.  Motor speeds and
accelerations are periodic central differences of the motor angles on the uniform grid of the wingbeat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from robur_opt.models.drive_model import lever_torques as drive_lever_torques
from robur_opt.models.linkage import LinkageConfigurationError
from robur_opt.models.linkage_trajectory import CrankTrajectory, crank_trajectory
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.wing_drive import WingDrive

MOTORS = (("front", "u1"), ("front", "u2"), ("rear", "u3"), ("rear", "u4"))
BINDING_MARGIN = 0.03
"""A motor limit with less margin than this (a fraction of the limit) is reported as binding: the mechanism
OCP holds the motor limits 2 % inside."""


def turns_per_period(values: np.ndarray) -> float:
    """Angle gained per period [rad] by samples over one period without its end point: whole turns (a
    revolving crank gains 2 pi, an oscillating one 0), from the linear extrapolation of the last step."""
    extrapolated_end = 2 * values[-1] - values[-2]
    return 2 * math.pi * round((extrapolated_end - values[0]) / (2 * math.pi))


def periodic_derivative(t: np.ndarray, values: np.ndarray, period: float) -> np.ndarray:
    """Central difference of samples on a uniform grid covering one period exactly (``t[-1] + dt = period``),
    allowing the angle to gain whole turns per period (a revolving crank)."""
    n = len(values)
    dt = period / n
    if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-12):
        raise ValueError("periodic_derivative needs a uniform grid of one period without its end point")
    drift = turns_per_period(values)
    following = np.append(values[1:], values[0] + drift)
    preceding = np.insert(values[:-1], 0, values[-1] - drift)
    return (following - preceding) / (2 * dt)


@dataclass
class MotorTrajectory:
    """Everything about the four motors along one period (arrays of the grid length)."""

    t: np.ndarray
    period: float
    cranks: dict[str, CrankTrajectory]
    columns: dict[str, np.ndarray]
    report: dict[str, Any]


def _crank(link, t, theta, period) -> CrankTrajectory:
    try:
        return crank_trajectory(link, t, theta, period, mode="revolving")
    except LinkageConfigurationError:
        return crank_trajectory(link, t, theta, period, mode="oscillating")


def mechanism_motors(motor: BrushlessMotor, gear_ratios: dict[str, float] | None = None) -> dict[str, BrushlessMotor]:
    """The motors of each mechanism (``front``, ``rear``): ``motor`` behind each mechanism's gearhead
    (``gear_ratios``: name -> ratio; the motor's own ratio for both when None)."""
    if gear_ratios is None:
        return {"front": motor, "rear": motor}
    return {name: motor.with_gear_ratio(gear_ratios[name]) for name in ("front", "rear")}


def lever_torques(drive: WingDrive, tau_one_wing: np.ndarray) -> dict[str, np.ndarray]:
    """Lever torques of the front and rear mechanisms [N m] from one-wing joint torques (n x 4 or n x 2)."""
    front, rear = drive_lever_torques(drive.bevel_ratio, tau_one_wing[:, 0], tau_one_wing[:, 1])
    return {"front": front, "rear": rear}


def drive_wingbeat(drive: WingDrive, motor: BrushlessMotor, t: np.ndarray, q: np.ndarray, tau_one_wing: np.ndarray,
                   period: float, gear_ratios: dict[str, float] | None = None) -> MotorTrajectory:
    """Motors for joint angles ``q`` (n x 4) and one-wing torques (n x 4) on a uniform grid over one period:
    crank inputs by the closed-form inverse kinematics (a revolving crank where the wingbeat allows, else an
    oscillating one), motor speeds and accelerations by periodic central differences of the motor angles.
    ``gear_ratios``: see :func:`mechanism_motors`.  (A mechanism-in-the-loop solution has its own crank
    motion: :func:`crank_motion_feasibility`.)"""
    t = np.asarray(t, float)
    theta_front, theta_rear = drive.mechanism_angles(q[:, 0], q[:, 1])
    cranks = {"front": _crank(drive.front, t, theta_front, period), "rear": _crank(drive.rear, t, theta_rear, period)}
    speeds, accelerations = {}, {}
    for (_, label), angle in zip(MOTORS, _motor_angles(cranks)):
        speeds[label] = periodic_derivative(t, angle, period)
        accelerations[label] = periodic_derivative(t, speeds[label], period)
    return motor_feasibility(drive, mechanism_motors(motor, gear_ratios), t, period, cranks, speeds, accelerations,
                             lever_torques(drive, tau_one_wing))


def crank_motion_feasibility(drive: WingDrive, motors: dict[str, BrushlessMotor], t: np.ndarray, period: float,
                             crank_inputs: np.ndarray, speeds: np.ndarray, accelerations: np.ndarray,
                             tau_one_wing: np.ndarray, modes: dict[str, str]) -> MotorTrajectory:
    """:func:`motor_feasibility` of a mechanism-in-the-loop motion: crank inputs ``alpha_f, phi_f, alpha_r,
    phi_r`` (n x 4) with the motors' own output speeds and accelerations (n x 4, ``u1..u4``: exact, from the
    solution's polynomials, or interpolated from them, never differenced), one-wing torques (n x 4) and each
    crank's mode (``front``, ``rear``)."""
    cranks = {}
    for name, link, (ia, ip) in (("front", drive.front, (0, 1)), ("rear", drive.rear, (2, 3))):
        alpha, phi = crank_inputs[:, ia], crank_inputs[:, ip]
        u1, u2 = link.motor_angles(alpha, phi)
        cranks[name] = CrankTrajectory(t, link.theta(alpha, phi), alpha, phi, u1, u2, modes[name])
    labels = [label for _, label in MOTORS]
    return motor_feasibility(drive, motors, t, period, cranks, dict(zip(labels, speeds.T)),
                             dict(zip(labels, accelerations.T)), lever_torques(drive, tau_one_wing))


def _motor_angles(cranks: dict[str, CrankTrajectory]) -> list[np.ndarray]:
    return [cranks["front"].u1, cranks["front"].u2, cranks["rear"].u1, cranks["rear"].u2]


def motor_feasibility(drive: WingDrive, motors: dict[str, BrushlessMotor], t: np.ndarray, period: float,
                      cranks: dict[str, CrankTrajectory], speeds: dict[str, np.ndarray],
                      accelerations: dict[str, np.ndarray], lever: dict[str, np.ndarray]) -> MotorTrajectory:
    """The one feasibility check of a drive motion, used by the mechanism OCP's verification and by export.

    Given, at times ``t``, each mechanism's crank motion (``cranks``), each motor's output speed and
    acceleration (``speeds``, ``accelerations``: label -> array; exact or differenced) and the lever torques
    (``lever``), the exact motor model (:meth:`BrushlessMotor.operating_point`, ``motors``: the motor of each
    mechanism) gives the columns and the report: per mechanism the rod condition, the configuration margins
    and the lever torque; per motor current, speed and electrical power against their limits, each with its
    worst point and margin (``1 - worst / limit``); ``feasible`` when every margin is positive, and
    ``binding_limits``, the motor limits within :data:`BINDING_MARGIN` of binding (e.g. ``"u1 current"``).
    """
    columns: dict[str, np.ndarray] = {"t_s": t}
    report: dict[str, Any] = {"mechanisms": {}, "motors": {}}
    links = {"front": drive.front, "rear": drive.rear}
    angles = dict(zip((label for _, label in MOTORS), _motor_angles(cranks)))
    for name in ("front", "rear"):
        link, crank, motor = links[name], cranks[name], motors[name]
        torques = link.motor_torques(crank.alpha, crank.phi, lever[name])
        margins = link.configuration_margins(crank.alpha, crank.phi)
        report["mechanisms"][name] = {
            "crank_mode": crank.mode, "gear_ratio": motor.gear_ratio,
            "rod_condition_margin": link.L / (math.sqrt(2) * link.b) - 1.0,   # published: |phi| <= 45 deg
            "rod_condition_for_half_phases_used": _rod_condition(link, t, crank.phi),
            **{f"min_{key}_margin": _worst(t, values) for key, values in margins.items() if key != "dead_point"},
            "lever_torque_max_N_m": float(np.max(np.abs(lever[name]))),
        }
        for i, label in enumerate(("u1", "u2") if name == "front" else ("u3", "u4")):
            speed, torque = speeds[label], torques[i]
            point = motor.operating_point(torque, speed, accelerations[label])
            columns[f"{label}_rad"] = angles[label]
            columns[f"{label}_rad_s"] = speed
            columns[f"{label}_N_m"] = torque
            columns[f"{label}_current_A"] = point["current_A"]
            columns[f"{label}_electrical_W"] = point["electrical_power_W"]
            report["motors"][label] = {
                "current": _limit(t, np.abs(point["current_A"]), motor.max_current_A),
                "speed": _limit(t, np.abs(speed), motor.max_output_speed_rad_s),
                "electrical_power": _limit(t, point["electrical_power_W"], motor.max_electrical_power_W),
                "mean_electrical_power_W": float(np.mean(point["electrical_power_W"])),
                "mean_electrical_power_no_regeneration_W": float(np.mean(np.maximum(point["electrical_power_W"], 0))),
            }
    checks = [m["rod_condition_for_half_phases_used"]["margin"] for m in report["mechanisms"].values()]
    checks += [v["margin"] for m in report["mechanisms"].values() for key, v in m.items() if key.startswith("min_")]
    motor_margins = {f"{label} {kind}": m[kind]["margin"] for label, m in report["motors"].items()
                     for kind in ("current", "speed", "electrical_power")}
    report["feasible"] = bool(all(c > 0 for c in checks + list(motor_margins.values())))
    report["binding_limits"] = [name for name, margin in motor_margins.items() if margin < BINDING_MARGIN]
    report["mean_electrical_power_W"] = float(sum(m["mean_electrical_power_W"] for m in report["motors"].values()))
    report["mean_electrical_power_no_regeneration_W"] = float(
        sum(m["mean_electrical_power_no_regeneration_W"] for m in report["motors"].values()))
    return MotorTrajectory(t, period, cranks, columns, report)


def _rod_condition(link: Any, t: np.ndarray, phi: np.ndarray) -> dict[str, float]:
    """``L > 2 b |sin phi|`` at the largest half-phase used (the published ``L > sqrt(2) b`` is this at
    45 deg): the rod closes at every crank angle; margin ``L / (2 b |sin phi|) - 1`` and where."""
    sine = np.abs(np.sin(np.asarray(phi, float)))
    i = int(np.argmax(sine))
    margin = link.L / (2.0 * link.b * max(sine[i], 1e-12)) - 1.0   # finite (JSON): huge when phi = 0
    return {"margin": float(margin), "t_s": float(t[i]), "half_phase_rad": float(abs(phi[i]))}


def _worst(t: np.ndarray, values: np.ndarray) -> dict[str, float]:
    i = int(np.argmin(values))
    return {"margin": float(values[i]), "t_s": float(t[i])}


def _limit(t: np.ndarray, values: np.ndarray, limit: float) -> dict[str, float]:
    i = int(np.argmax(values))
    return {"worst": float(values[i]), "limit": limit, "margin": float(1.0 - values[i] / limit), "t_s": float(t[i])}
