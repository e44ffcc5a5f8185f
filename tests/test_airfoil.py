"""The S4083 section model: fit to the digitised polar, smoothness of every blend, safety at zero speed."""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from robur_opt.models.airfoil import load_s4083_data, s4083
from robur_opt.models.dynamics import default_flight_model

MODEL = s4083()
RE_REF = 2.0e5


def coefficient_function(reynolds: float, aspect_ratio: float, model=MODEL) -> ca.Function:
    alpha = ca.SX.sym("alpha")
    cl, cd, x_cp = model.coefficients(alpha, reynolds, aspect_ratio)
    outputs = [cl, cd, x_cp, ca.gradient(cl, alpha), ca.gradient(cd, alpha)]
    return ca.Function("c", [alpha], outputs)


def evaluate(function: ca.Function, alpha: np.ndarray) -> list[np.ndarray]:
    return [np.asarray(o).ravel() for o in function(alpha.reshape(1, -1))]


def test_lift_fit_matches_digitised_points():
    data = load_s4083_data()
    cl, *_ = evaluate(coefficient_function(RE_REF, 1e12), np.radians(data["lift"]["alpha_deg"]))
    np.testing.assert_allclose(cl, data["lift"]["cl"], atol=0.03)
    # zero-lift angle and slope are physical, not just fitted numbers
    assert math.degrees(MODEL.zero_lift_angle) == pytest.approx(-2.95, abs=0.3)
    assert MODEL.lift_slope == pytest.approx(6.1, abs=0.4)


def test_drag_polar_matches_digitised_points():
    data = load_s4083_data()
    grid = np.radians(np.linspace(-6.0, 20.0, 5201))
    cl, cd, *_ = evaluate(coefficient_function(RE_REF, 1e12), grid)
    pre_stall = slice(0, int(np.argmax(cl)) + 1)
    cd_at_cl = np.interp(np.minimum(data["drag"]["cl"], cl.max()), cl[pre_stall], cd[pre_stall])
    np.testing.assert_allclose(cd_at_cl, data["drag"]["cd"], atol=0.004)
    assert cl.max() == pytest.approx(1.30, abs=0.03)


def test_low_reynolds_lowers_the_lift_slope_as_measured():
    h = 1e-4
    for reynolds, slope in ((6.0e4, 4.8), (2.0e5, 6.1)):
        cl, *_ = evaluate(coefficient_function(reynolds, 1e12), np.array([MODEL.zero_lift_angle - h, MODEL.zero_lift_angle + h]))
        assert (cl[1] - cl[0]) / (2 * h) == pytest.approx(slope * MODEL.lift_slope / 6.1, rel=0.01)


def test_finite_span_lowers_slope_by_helmholtz_factor_and_adds_induced_drag():
    aspect_ratio = 6.0
    attached_only = replace(MODEL, stall_angle=1.5, stall_width=0.01)  # blend weight exactly 1 near zero lift
    f2 = coefficient_function(RE_REF, 1e12, attached_only)
    f3 = coefficient_function(RE_REF, aspect_ratio, attached_only)
    a = np.array([MODEL.zero_lift_angle])
    slope_2d, slope_3d = evaluate(f2, a)[3][0], evaluate(f3, a)[3][0]
    expected = slope_2d / (1 + slope_2d / (math.pi * 0.9 * aspect_ratio))
    assert slope_3d == pytest.approx(expected, rel=1e-10)
    alpha = np.array([math.radians(4.0)])
    cl3, cd3 = evaluate(f3, alpha)[0][0], evaluate(f3, alpha)[1][0]
    assert cd3 > evaluate(f2, alpha)[1][0] + 0.8 * cl3**2 / (math.pi * 0.9 * aspect_ratio)


@pytest.mark.parametrize("aspect_ratio", [1e12, 4.5, 10.0])
def test_coefficients_are_c1_over_the_full_circle(aspect_ratio):
    """First derivatives continuous: on a fine grid, neighbouring slopes differ by O(h), including at +-180."""
    f = coefficient_function(RE_REF, aspect_ratio)
    h = 2e-5
    alpha = np.arange(-math.pi + h / 2, math.pi, h)
    cl, cd, x_cp, dcl, dcd = evaluate(f, alpha)
    for values, slopes in ((cl, dcl), (cd, dcd)):
        assert np.all(np.isfinite(values)) and np.all(np.isfinite(slopes))
        assert np.max(np.abs(np.diff(values))) < 50 * h      # no jump in the value
        assert np.max(np.abs(np.diff(slopes))) < 2000 * h    # no jump in the slope (|f''| < 2000)
    # across the +-180 deg seam
    seam = evaluate(f, np.array([math.pi - 1e-7, -math.pi + 1e-7]))
    for k in range(5):
        assert abs(seam[k][0] - seam[k][1]) < 1e-5
    # broadside: flat-plate normal force, Viterna-Corrigan Cd90
    cl90, cd90 = evaluate(f, np.array([math.pi / 2]))[:2]
    assert abs(cl90[0]) < 1e-7  # the attached part's weight is e^-19 there
    assert cd90[0] == pytest.approx(MODEL.flat_plate_cd0 + 1.11 + 0.018 * min(aspect_ratio, 50.0), rel=1e-7)


def test_zero_relative_speed_is_safe():
    """At rest (every velocity zero) the dynamics and their derivatives are finite: no NaN at V = 0."""
    model = default_flight_model()
    q, qd = ca.SX.sym("q", 7), ca.SX.sym("qd", 7)
    outputs = model.dynamics(q, qd, ca.DM.zeros(4), ca.DM([0.2, 7.0]), model.parameter_values, ca.DM(0, 1))
    jac = ca.Function("j", [q, qd], [ca.jacobian(ca.vertcat(outputs[0], outputs[1]), qd), outputs[0], outputs[1]])
    for angles in (np.zeros(7), np.array([0, 0, 0.3, 0.5, -0.2, 0.4, 0.1])):
        results = jac(angles, np.zeros(7))
        for value in results:
            assert np.all(np.isfinite(np.asarray(value)))
        # the strip forces vanish with the speed: only gravity and inertia remain
        assert float(results[1][1]) < 0
