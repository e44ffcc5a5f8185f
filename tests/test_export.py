"""Wingbeat -> motors: exported angles round-trip to the wing angles, power flows through the linkage by
virtual work, and an infeasible trajectory is refused."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from robur_opt.cli.main import main
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.motor_drive import drive_wingbeat, periodic_derivative
from robur_opt.models.wing_drive import WingDrive


@pytest.fixture(scope="module")
def solution_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("wt")
    assert main(["solve", "--speed", "10", "--wind-tunnel", "--N", "10", "--out", str(folder)]) == 0
    return folder


def test_export_round_trip_to_the_wing_angles(solution_folder, tmp_path):
    out = tmp_path / "motors.csv"
    assert main(["export", str(solution_folder), "--rate", "2000", "--periods", "2", "--force", "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    columns = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    sidecar = json.loads(out.with_suffix(".json").read_text())
    for key in ("period_s", "frequency_Hz", "front", "rear", "bevel_ratio", "feasibility"):
        assert key in sidecar
    assert set(sidecar["front"]) == {"a_m", "b_m", "L_m"} and isinstance(sidecar["feasibility"]["feasible"], bool)
    drive = WingDrive.from_config()
    _, _, theta_front = drive.front.from_motor_angles(columns["u1_rad"], columns["u2_rad"])
    _, _, theta_rear = drive.rear.from_motor_angles(columns["u3_rad"], columns["u4_rad"])
    dihedral, incidence = drive.wing_angles(theta_front, theta_rear)
    with np.load(solution_folder / "trajectory.npz") as data:
        t_ocp, q_ocp = data["t"], data["q"]
    period = sidecar["period_s"]
    phase = columns["t_s"] % period
    np.testing.assert_allclose(dihedral, np.interp(phase, t_ocp, q_ocp[:, 0]), atol=1e-9)
    np.testing.assert_allclose(incidence, np.interp(phase, t_ocp, q_ocp[:, 1]), atol=1e-9)
    assert columns["t_s"][-1] == pytest.approx(2 * period - period / round(period * 2000), rel=1e-9)


def test_power_reaches_the_motors_by_virtual_work():
    """sum over motors of tau u_dot equals the wing power 2 (tau_d dihedral_dot + tau_i incidence_dot)."""
    period, n = 0.25, 2000
    t = np.arange(n) * period / n
    w = 2 * math.pi / period
    q = np.column_stack([math.radians(40) * np.cos(w * t), math.radians(8) * np.sin(w * t), 0 * t, 0 * t])
    tau = np.column_stack([-0.8 * np.sin(w * t) + 0.3, 0.05 * np.cos(w * t), 0 * t, 0 * t])
    motors = drive_wingbeat(WingDrive.from_config(), BrushlessMotor.from_config(), t, q, tau, period)
    c = motors.columns
    motor_power = sum(c[f"{m}_N_m"] * c[f"{m}_rad_s"] for m in ("u1", "u2", "u3", "u4"))
    qd = np.column_stack([periodic_derivative(t, q[:, k], period) for k in range(2)])
    wing_power = 2 * (tau[:, 0] * qd[:, 0] + tau[:, 1] * qd[:, 1])
    np.testing.assert_allclose(motor_power, wing_power, atol=2e-3 * np.max(np.abs(wing_power)))


def test_periodic_derivative_of_a_revolving_angle():
    period, n = 0.5, 400
    t = np.arange(n) * period / n
    w = 2 * math.pi / period
    angle = w * t + 0.3 * np.sin(w * t)          # one turn per period plus a wobble
    np.testing.assert_allclose(periodic_derivative(t, angle, period), w + 0.3 * w * np.cos(w * t), rtol=1e-3)


def _motor_file(folder, max_current_A):
    path = folder / f"motor_{max_current_A:g}.toml"
    values = BrushlessMotor.from_config().as_dict() | {"max_current_A": max_current_A, "max_electrical_power_W": 1e6,
                                                       "max_motor_speed_rad_s": 1e7}
    path.write_text("\n".join(f"{k} = {v!r}" for k, v in values.items()) + "\n")
    return path


def test_infeasible_export_is_refused(solution_folder, tmp_path, capsys):
    out = tmp_path / "refused.csv"
    status = main(["export", str(solution_folder), "--motor", str(_motor_file(tmp_path, 1e-3)), "--out", str(out)])
    assert status == 7 and "refused" in capsys.readouterr().err
    assert not out.exists() and not out.with_suffix(".json").exists()
    strong = tmp_path / "strong.csv"
    assert main(["export", str(solution_folder), "--motor", str(_motor_file(tmp_path, 1e6)), "--out", str(strong)]) == 0
    assert json.loads(strong.with_suffix(".json").read_text())["feasibility"]["feasible"] is True
