"""Closed forms of the parallel linkage against CasADi's automatic derivative and central differences."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robur_opt.models.linkage import (
    LinkageConfigurationError,
    LinkageDesignError,
    ParallelLinkage,
    flapping_angle,
    motor_angles_expr,
)
from robur_opt.models.wing_drive import WingDrive

LINK = WingDrive.from_config().front
alphas = st.floats(min_value=-math.pi, max_value=math.pi)
phis = st.floats(min_value=0.05, max_value=1.45)


def _ad_derivatives(link: ParallelLinkage):
    alpha, phi = ca.SX.sym("alpha"), ca.SX.sym("phi")
    theta = flapping_angle(alpha, phi, link.a, link.b, link.L)
    u1, u2 = motor_angles_expr(alpha, phi, link.a, link.b, link.L)
    jac_theta = ca.jacobian(theta, ca.vertcat(alpha, phi))
    jac_u = ca.jacobian(ca.vertcat(u1, u2), ca.vertcat(alpha, phi))
    # dtheta/du = dtheta/d(alpha,phi) * inv(du/d(alpha,phi)), all by AD
    dtheta_du = ca.mtimes(jac_theta, ca.inv(jac_u))
    return ca.Function("ad", [alpha, phi], [jac_theta, dtheta_du])


AD = _ad_derivatives(LINK)


def _assemblable(alpha: float, phi: float) -> bool:
    margins = LINK.configuration_margins(alpha, phi)
    return bool(margins["sqrt_argument"] > 1e-3 and margins["lever"] > 1e-3 and margins["pivot_distance"] > 1e-3)


def test_lambda_alpha_phi_form_matches_crank_closure():
    """lambda(alpha, phi) equals the closure written with the two crank angles alpha1, alpha2."""
    rng = np.random.default_rng(0)
    alpha = rng.uniform(-math.pi, math.pi, 500)
    phi = rng.uniform(0.0, 1.5, 500)
    a1, a2 = alpha - phi, alpha + phi
    b, L = LINK.b, LINK.L
    lam_direct = np.sqrt(L**2 - b**2 * (np.sin(a1) - np.sin(a2)) ** 2) + b * (np.cos(a1) - np.cos(a2))
    np.testing.assert_allclose(LINK.lam(alpha, phi), lam_direct, rtol=0, atol=1e-15)
    # and the rod really has length L: crank tips at b e^{i a1} and lambda + b e^{i a2}
    tip1 = b * np.exp(1j * a1)
    tip2 = LINK.lam(alpha, phi) + b * np.exp(1j * a2)
    np.testing.assert_allclose(np.abs(tip2 - tip1), L, rtol=1e-13)


@settings(max_examples=200, deadline=None)
@given(alphas, phis)
def test_jacobians_against_ad_and_central_difference(alpha, phi):
    if not _assemblable(alpha, phi):
        return
    j_alpha, j_phi = LINK.jacobians(alpha, phi)
    jac_theta, _ = AD(alpha, phi)
    np.testing.assert_allclose([float(j_alpha), float(j_phi)], np.asarray(jac_theta).ravel(), rtol=1e-9, atol=1e-11)
    h = 1e-6
    fd_alpha = (LINK.theta(alpha + h, phi) - LINK.theta(alpha - h, phi)) / (2 * h)
    fd_phi = (LINK.theta(alpha, phi + h) - LINK.theta(alpha, phi - h)) / (2 * h)
    np.testing.assert_allclose([float(j_alpha), float(j_phi)], [float(fd_alpha), float(fd_phi)], rtol=1e-5, atol=1e-6)


@settings(max_examples=200, deadline=None)
@given(alphas, phis)
def test_motor_jacobian_against_ad_and_central_difference(alpha, phi):
    if not _assemblable(alpha, phi):
        return
    margins = LINK.configuration_margins(alpha, phi)
    if abs(float(margins["motor_jacobian"])) < 0.05:
        return
    d1, d2 = LINK.motor_jacobian(alpha, phi)
    _, dtheta_du = AD(alpha, phi)
    np.testing.assert_allclose([float(d1), float(d2)], np.asarray(dtheta_du).ravel(), rtol=1e-8, atol=1e-10)
    # central difference through the inverse kinematics: perturb one motor, hold the other
    u1, u2 = LINK.motor_angles(alpha, phi)
    h = 1e-6
    fd = []
    for du1, du2 in ((h, 0.0), (0.0, h)):
        theta_p = LINK.from_motor_angles(u1 + du1, u2 + du2, phi_guess=phi)[2]
        theta_m = LINK.from_motor_angles(u1 - du1, u2 - du2, phi_guess=phi)[2]
        fd.append(float((theta_p - theta_m) / (2 * h)))
    np.testing.assert_allclose([float(d1), float(d2)], fd, rtol=1e-5, atol=1e-6)


@settings(max_examples=200, deadline=None)
@given(alphas, phis)
def test_inverse_forward_round_trip(alpha, phi):
    if not _assemblable(alpha, phi) or float(LINK.configuration_margins(alpha, phi)["motor_jacobian"]) < 0.05:
        return
    u1, u2 = LINK.motor_angles(alpha, phi)
    alpha_back, phi_back, theta_back = LINK.from_motor_angles(u1, u2, phi_guess=phi + 0.05)
    assert abs(float(alpha_back) - alpha) < 1e-12
    assert abs(float(phi_back) - phi) < 1e-10
    assert abs(float(theta_back) - float(LINK.theta(alpha, phi))) < 1e-10


@settings(max_examples=100, deadline=None)
@given(st.floats(min_value=0.05, max_value=1.0), st.floats(min_value=-1.0, max_value=1.0))
def test_motor_torques_by_virtual_work(alpha_frac, wing_torque):
    """tau . du = wing_torque dtheta for any small motor displacement (central difference of the work)."""
    alpha, phi = alpha_frac * math.pi / 2, 1.0
    tau1, tau2 = LINK.motor_torques(alpha, phi, wing_torque)
    u1, u2 = LINK.motor_angles(alpha, phi)
    direction = np.array([0.6, -0.8])
    h = 1e-6
    theta_p = LINK.from_motor_angles(u1 + h * direction[0], u2 + h * direction[1], phi_guess=phi)[2]
    theta_m = LINK.from_motor_angles(u1 - h * direction[0], u2 - h * direction[1], phi_guess=phi)[2]
    wing_work_rate = wing_torque * float(theta_p - theta_m) / (2 * h)
    motor_work_rate = float(tau1) * direction[0] + float(tau2) * direction[1]
    assert motor_work_rate == pytest.approx(wing_work_rate, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("theta_max_deg", [10.0, 30.0, 45.0, 60.0, 64.0])
def test_amplitude_law_against_sampled_maximum(theta_max_deg):
    phi = float(LINK.half_phase_for_amplitude(math.radians(theta_max_deg)))
    alpha = np.linspace(-math.pi, math.pi, 200001)
    theta = LINK.theta(alpha, phi)
    assert math.degrees(theta.max()) == pytest.approx(theta_max_deg, abs=1e-7)
    assert math.degrees(-theta.min()) == pytest.approx(theta_max_deg, abs=1e-7)
    assert abs(np.cos(alpha[np.argmax(theta)])) < 1e-4  # extremes where cos(alpha) = 0


def test_rod_condition_guarantees_assembly_for_half_phase_up_to_45_deg():
    """With L just above sqrt(2) b the closure root stays real for |phi| <= 45 deg and fails beyond."""
    link = ParallelLinkage(a=0.05, b=0.02, L=math.sqrt(2) * 0.02 * 1.0001)
    alpha = np.linspace(-math.pi, math.pi, 3601)
    assert np.all(link.configuration_margins(alpha, math.pi / 4)["sqrt_argument"] > 0)
    assert np.all(link.configuration_margins(alpha, math.pi / 4)["pivot_distance"] > 0)
    assert np.any(link.configuration_margins(alpha, math.pi / 4 + 0.02)["sqrt_argument"] < 0)


def test_parallel_singularity_iff_crank_longer_than_lever():
    """1 + J_phi changes sign over a revolution exactly when b > a (derivation in docs/linkage.md)."""
    alpha = np.linspace(-math.pi, math.pi, 7201)
    for b, crosses in ((0.018, False), (0.0199, False), (0.0201, True), (0.03, True)):
        link = ParallelLinkage(a=0.02, b=b, L=0.09)
        for theta_max in np.radians([5.0, 30.0, 60.0]):
            if theta_max > link.max_amplitude():
                continue
            phi = float(link.half_phase_for_amplitude(theta_max))
            margin = link.configuration_margins(alpha, phi)["motor_jacobian"]
            assert bool(np.any(margin < 0)) is crosses


@pytest.mark.parametrize(
    "a, b, L, word",
    [(0.02, 0.02, 0.028, "rod condition"), (-0.02, 0.018, 0.045, "a="), (0.02, 0.0, 0.045, "b="),
     (0.02, 0.018, float("nan"), "L=")],
)
def test_bad_dimensions_rejected_with_named_error(a, b, L, word):
    with pytest.raises(LinkageDesignError) as error:
        ParallelLinkage(a=a, b=b, L=L)
    message = str(error.value)
    assert word in message
    assert "a=" in message and "b=" in message and "L=" in message


def test_unreachable_amplitude_names_the_range():
    with pytest.raises(LinkageConfigurationError, match=r"must lie in \[0, 64.16"):
        LINK.half_phase_for_amplitude(math.radians(70.0))


def test_symbolic_expressions_match_numeric():
    alpha, phi = ca.SX.sym("alpha"), ca.SX.sym("phi")
    expressions = LINK.symbolic(alpha, phi)
    f = ca.Function("f", [alpha, phi], [expressions["theta"], expressions["J_alpha"]])
    theta, j_alpha = f(0.3, 0.9)
    assert float(theta) == pytest.approx(float(LINK.theta(0.3, 0.9)), abs=1e-15)
    assert float(j_alpha) == pytest.approx(float(LINK.jacobians(0.3, 0.9)[0]), abs=1e-15)
