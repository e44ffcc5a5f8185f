"""The symbolic drive (crank inputs -> joints and motors) against the numeric linkage, finite differences,
virtual work and the motor model."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from robur_opt.models.drive_model import drive_kinematics, motor_loads
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.wing_drive import WingDrive

DRIVE = WingDrive.from_config()
MOTOR = BrushlessMotor.from_config()


def drive_function(motor: BrushlessMotor = MOTOR) -> ca.Function:
    c, cd, cdd, tau, op, om = (ca.SX.sym(n, k) for n, k in (("c", 4), ("cd", 4), ("cdd", 4), ("tau", 2),
                                                            ("op", 4), ("om", 4)))
    kin = drive_kinematics(DRIVE, c, cd, cdd)
    loads = motor_loads(DRIVE, motor, kin, tau[0], tau[1], op, om)
    return ca.Function("drive", [c, cd, cdd, tau, op, om],
                       [kin["q"], kin["qd"], kin["qdd"], kin["u"], kin["ud"], kin["udd"], loads["tau_u"],
                        loads["current"], loads["electrical_power"]])


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    c = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(0.3, 1.2), rng.uniform(-np.pi, np.pi), rng.uniform(0.3, 1.2)])
    return c, rng.normal(scale=20.0, size=4), rng.normal(scale=300.0, size=4)


def test_joint_and_motor_angles_match_the_numeric_linkage():
    f = drive_function()
    rng = np.random.default_rng(0)
    for _ in range(20):
        c, cd, cdd = random_state(rng)
        q, _, _, u = (np.asarray(v).ravel() for v in f(c, cd, cdd, np.zeros(2), np.zeros(4), np.zeros(4))[:4])
        theta_front, theta_rear = DRIVE.front.theta(c[0], c[1]), DRIVE.rear.theta(c[2], c[3])
        np.testing.assert_allclose(q, np.ravel(DRIVE.wing_angles(theta_front, theta_rear)), atol=1e-12)
        u_front, u_rear = DRIVE.front.motor_angles(c[0], c[1]), DRIVE.rear.motor_angles(c[2], c[3])
        np.testing.assert_allclose(u, np.ravel([*u_front, *u_rear]), atol=1e-12)


def test_rates_and_accelerations_match_central_differences_along_a_path():
    f = drive_function()
    rng = np.random.default_rng(1)
    c0, c1, c2 = random_state(rng)

    def at(t: float) -> list[np.ndarray]:
        c, cd, cdd = c0 + c1 * t + 0.5 * c2 * t**2, c1 + c2 * t, c2
        return [np.asarray(v).ravel() for v in f(c, cd, cdd, np.zeros(2), np.zeros(4), np.zeros(4))[:6]]

    t, h = 0.01, 1e-5
    now, ahead, behind = at(t), at(t + h), at(t - h)
    for position, rate, acceleration in ((0, 1, 2), (3, 4, 5)):
        np.testing.assert_allclose(now[rate], (ahead[position] - behind[position]) / (2 * h), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(now[acceleration], (ahead[rate] - behind[rate]) / (2 * h), rtol=1e-5, atol=1e-4)


def test_motor_torques_do_the_wings_virtual_work():
    """sum_i tau_u,i udot_i = 2 tau_dihedral qdot_dihedral + 2 tau_incidence qdot_incidence (both wings)."""
    f = drive_function()
    rng = np.random.default_rng(2)
    for _ in range(20):
        c, cd, cdd = random_state(rng)
        tau = rng.normal(size=2)
        _, qd, _, _, ud, _, tau_u, _, _ = (np.asarray(v).ravel() for v in f(c, cd, cdd, tau, np.zeros(4), np.zeros(4)))
        assert tau_u @ ud == pytest.approx(2 * tau @ qd, rel=1e-9, abs=1e-12)


def test_current_and_electrical_power_match_the_motor_model():
    """Driving: equal to BrushlessMotor.operating_point; back-driven: the current is an upper bound (no rotor
    inertia, so only the gear reflection differs)."""
    motor = dataclasses.replace(MOTOR, rotor_inertia_kg_m2=1e-15)
    f = drive_function(motor)
    rng = np.random.default_rng(3)
    for _ in range(20):
        c, cd, cdd = random_state(rng)
        tau = rng.normal(size=2)
        _, _, _, _, ud, udd, tau_u, _, _ = (np.asarray(v).ravel() for v in f(c, cd, cdd, tau, np.zeros(4), np.zeros(4)))
        power = tau_u * ud
        split = np.maximum(power, 0), np.maximum(-power, 0)
        current, electrical = (np.asarray(v).ravel() for v in f(c, cd, cdd, tau, *split)[7:9])
        exact = motor.operating_point(tau_u, ud, udd)
        driving = power >= 0
        np.testing.assert_allclose(current[driving], exact["current_A"][driving], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(electrical[driving], exact["electrical_power_W"][driving], rtol=1e-9, atol=1e-9)
        assert np.all(np.abs(current[~driving]) >= np.abs(exact["current_A"][~driving]) - 1e-12)
