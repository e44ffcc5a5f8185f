"""Physics of the flight model: Kane = Lagrange, left/right symmetry, trimmed glide by hand, energy balance."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import simpson

from robur_opt.models.airfoil import s4083
from robur_opt.models.dynamics import default_flight_model
from robur_opt.models.vehicle import WingGeometry, tail_area, total_mass
from robur_opt.models.wingbeat import default_genes, sample_joint_motion
from robur_opt.simulation.flight import N_STATE, FlightSimulator
from robur_opt.simulation.glide import trim_glide

MODEL = default_flight_model()
MORPHOLOGY = [0.22, 6.5]


def test_kane_mass_matrix_and_bias_equal_the_lagrangian():
    q, qd, m = ca.SX.sym("q", 7), ca.SX.sym("qd", 7), ca.SX.sym("m", 2)
    mass_matrix, bias = MODEL.inertial_terms(q, qd, m)
    kinetic, potential = MODEL.energies(q, qd, m)
    lagrange_mass = ca.hessian(kinetic, qd)[0]
    lagrange_bias = ca.mtimes(ca.jacobian(ca.gradient(kinetic, qd), q), qd) - ca.gradient(kinetic, q) + ca.gradient(potential, q)
    f = ca.Function("f", [q, qd, m], [mass_matrix - lagrange_mass, bias - lagrange_bias, mass_matrix])
    rng = np.random.default_rng(3)
    for _ in range(5):
        d_mass, d_bias, mass = f(rng.normal(size=7), 5 * rng.normal(size=7), MORPHOLOGY)
        assert np.max(np.abs(np.asarray(d_mass))) < 1e-12
        assert np.max(np.abs(np.asarray(d_bias))) < 1e-10
        assert np.all(np.linalg.eigvalsh(np.asarray(mass)) > 0)


def test_left_and_right_wings_are_mirror_images():
    q, qd, m = ca.SX.sym("q", 7), ca.SX.sym("qd", 7), ca.SX.sym("m", 2)
    right, left = MODEL.aero_terms(q, qd, m, side=1), MODEL.aero_terms(q, qd, m, side=-1)
    f = ca.Function("f", [q, qd, m], [right.wing, left.wing, right.wing_force_world, left.wing_force_world,
                                      right.wing_moment_world, left.wing_moment_world])
    rng = np.random.default_rng(4)
    for _ in range(5):
        state = np.concatenate([rng.normal(size=3), rng.uniform(-0.8, 0.8, 4)])
        rates = np.concatenate([[9.0, 0.5, 0.3], 10 * rng.normal(size=4)])
        g_r, g_l, f_r, f_l, m_r, m_l = (np.asarray(v).ravel() for v in f(state, rates, MORPHOLOGY))
        np.testing.assert_allclose(g_l, g_r, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f_l, f_r * [1, -1, 1], rtol=1e-12, atol=1e-12)   # side force cancels
        np.testing.assert_allclose(m_l, m_r * [-1, 1, -1], rtol=1e-12, atol=1e-12)  # roll and yaw cancel
        assert abs(f_r[1]) > 1e-3  # the check is not vacuous: each wing alone has a side force


def test_trimmed_glide_angle_against_hand_computation():
    """Rigid flat wing (no dihedral, sweep or motion): tan(-gamma) = D/L from the section coefficients."""
    config = MODEL.config
    incidence = math.radians(4.0)
    trim = trim_glide(MODEL, MORPHOLOGY[0], MORPHOLOGY[1], incidence)
    speed, gamma, pitch = trim.speed_m_s, trim.flight_path_angle_rad, trim.pitch_rad
    rho, nu = config["environment"]["air_density_kg_m3"], config["environment"]["kinematic_viscosity_m2_s"]
    geometry = WingGeometry(*MORPHOLOGY)
    s_tail = tail_area(config, MORPHOLOGY[0])
    b_tail = math.sqrt(config["tail"]["aspect_ratio"] * s_tail)
    # every strip sees the same angle: pitch + incidence - gamma (wing), pitch + i_t - gamma (tail)
    cl_w, cd_w, _ = s4083().coefficients(pitch + incidence - gamma, speed * geometry.chord / nu, MORPHOLOGY[1])
    cl_t, cd_t, _ = MODEL.tail_airfoil.coefficients(pitch + config["tail"]["incidence_rad"] - gamma,
                                                   speed * s_tail / b_tail / nu, config["tail"]["aspect_ratio"])
    dynamic_pressure = 0.5 * rho * speed**2
    lift = dynamic_pressure * (MORPHOLOGY[0] * float(cl_w) + s_tail * float(cl_t))
    drag = dynamic_pressure * (MORPHOLOGY[0] * float(cd_w) + s_tail * float(cd_t)
                               + config["body"]["drag_coefficient"] * config["body"]["frontal_area_m2"])
    assert math.atan(drag / lift) == pytest.approx(-gamma, abs=1e-6)
    weight = float(total_mass(config, MORPHOLOGY[0])) * config["environment"]["gravity_m_s2"]
    assert math.hypot(lift, drag) == pytest.approx(weight, rel=1e-5)
    assert 5.0 < lift / drag < 25.0 and 4.0 < speed < 20.0  # a plausible small glider


def test_glide_is_steady_when_simulated_from_trim():
    trim = trim_glide(MODEL, MORPHOLOGY[0], MORPHOLOGY[1], math.radians(4.0))
    genes = np.zeros(12)
    genes[0:3] = [MORPHOLOGY[0], MORPHOLOGY[1], 2.0]
    genes[7] = math.radians(4.0)
    start = np.zeros(N_STATE)
    start[2] = trim.pitch_rad
    start[3:5] = trim.speed_m_s * np.array([math.cos(trim.flight_path_angle_rad), math.sin(trim.flight_path_angle_rad)])
    simulator = FlightSimulator(MODEL, max_time_step_s=2e-3, duration_s=1.0, compile_to_c=False)
    result, _ = simulator.run(genes[None, :], trim.speed_m_s, initial=start)
    final = result.final_state[:, 0]
    assert final[3:5] == pytest.approx(start[3:5], abs=1e-6)
    assert final[2] == pytest.approx(trim.pitch_rad, abs=1e-7)
    assert final[1] == pytest.approx(trim.speed_m_s * math.sin(trim.flight_path_angle_rad), rel=1e-6)
    assert result.mean_power_W[0] == pytest.approx(0.0, abs=1e-12)  # frozen joints do no work


def test_energy_balance_over_a_flapping_interval():
    """Work of the joint torques + work of the aerodynamic forces = change of kinetic + potential energy."""
    genes = default_genes(MODEL.config)
    genes[2] = 6.0
    simulator = FlightSimulator(MODEL, max_time_step_s=2.5e-4, duration_s=0.4, compile_to_c=False)
    _, history = simulator.run(genes[None, :], 10.0, record=True)
    states = history[0]
    t = states[:, 10]
    q_joint, qd_joint, qdd_joint = sample_joint_motion(t, genes)
    q = np.vstack([states[:, 0:3].T, q_joint])
    qd = np.vstack([states[:, 3:6].T, qd_joint])
    dynamics = MODEL.dynamics.map(len(t))
    out = dynamics(Q=q, Qdot=qd, joint_acceleration=qdd_joint, morphology=np.array(genes[0:2]),
                   parameters=MODEL.parameter_values)
    torque, aero, energy = (np.asarray(out[name]) for name in ("joint_torque", "aero_generalised_force", "energy"))
    joint_power = 2.0 * np.sum(torque * qd_joint, axis=0)      # both wings
    aero_power = np.sum(aero * qd, axis=0)
    work = simpson(joint_power + aero_power, x=t)
    change = energy[0, -1] - energy[0, 0]
    scale = simpson(np.abs(joint_power) + np.abs(aero_power), x=t)
    assert abs(work - change) < 1e-6 * scale
    assert scale > 1.0  # a real exchange of energy took place


def test_aerodynamic_forces_never_do_positive_work():
    """Passivity: the air can only take energy out of the vehicle (Q_aero . Qdot <= 0 in every state)."""
    q, qd, m = ca.SX.sym("q", 7), ca.SX.sym("qd", 7), ca.SX.sym("m", 2)
    terms = MODEL.aero_terms(q, qd, m)
    power = ca.Function("p", [q, qd, m], [ca.dot(2 * terms.wing + terms.tail + terms.fuselage, qd)])
    rng = np.random.default_rng(8)
    worst = -np.inf
    for _ in range(2000):
        state = np.concatenate([rng.normal(size=3), rng.uniform(-1, 1, 4)])
        rates = np.concatenate([rng.uniform(-5, 15, 3), 30 * rng.normal(size=4)])
        worst = max(worst, float(power(state, rates, [rng.uniform(0.1, 0.4), rng.uniform(4.5, 10)])))
    assert worst <= 1e-9


def test_harmonic_form_of_the_wingbeat_is_the_gene_form():
    """The best-sinusoid NLP's coordinates (incidences as c sin + s cos) give the module docstring's motion,
    its rates and accelerations are the time derivatives (CasADi's and a finite difference), and the genes
    come back from them (amplitude = hypot, phase = atan2)."""
    from robur_opt.models.wingbeat import genes_from_harmonic, harmonic_from_genes, harmonic_motion

    rng = np.random.default_rng(3)
    genes = default_genes(default_flight_model().config)
    t = np.linspace(0.0, 0.7, 11)
    for _ in range(5):
        genes[3:7] = rng.uniform(0.05, 0.7, 4)
        genes[7:9] = rng.uniform(-0.3, 0.3, 2)
        genes[9:12] = rng.uniform(-3.1, 3.1, 3)
        w = 2 * math.pi * genes[2]
        expected = np.vstack([genes[3] * np.sin(w * t), genes[7] + genes[4] * np.sin(w * t + genes[9]),
                              genes[5] * (1 - np.cos(w * t + genes[10])) / 2, genes[8] + genes[6] * np.sin(w * t + genes[11])])
        q, qd, qdd = sample_joint_motion(t, genes)
        assert np.max(np.abs(q - expected)) < 1e-14
        harmonic = harmonic_from_genes(genes)
        assert np.max(np.abs(genes_from_harmonic(genes[:2], genes[2], harmonic) - genes)) < 1e-14
        time = ca.SX.sym("t")
        angles, rates, accelerations = harmonic_motion(time, genes[2], harmonic)
        derivative = ca.Function("d", [time], [angles, rates, accelerations, ca.jacobian(angles, time),
                                               ca.jacobian(rates, time)])
        for k, instant in enumerate(t):
            a, r, acc, da, dr = (np.asarray(v).ravel() for v in derivative(instant))
            assert np.allclose(a, expected[:, k], atol=1e-14)
            assert np.allclose(r, da, atol=1e-12) and np.allclose(acc, dr, atol=1e-10)
            h = 1e-6
            finite = (np.asarray(derivative(instant + h)[0]).ravel() - np.asarray(derivative(instant - h)[0]).ravel()) / (2 * h)
            assert np.allclose(r, finite, atol=1e-6)
            assert np.allclose(qd[:, k], r, atol=1e-12) and np.allclose(qdd[:, k], acc, atol=1e-9)
