"""The unsteady aerodynamic models of the slot: Wagner's wake lag (Jones's two states per strip) against
Theodorsen's function, and the dynamic stall's separation lag against its own closed form and the
hysteresis a pitching aerofoil shows; both at rest are the strips, do no work they should not, and fly
and solve end to end."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.special import hankel2

import robur_opt.simulation.aero_states as aero_states
from robur_opt.models.aero_models import (JONES_WAGNER, DynamicStallStrips, LaggedStrips, QuasiSteadyStrips,
                                         WagnerStrips)
from robur_opt.models.dynamics import FlightModel, default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.models.airfoil import s4083
from robur_opt.simulation.pitching_section import pitching_section, section_function
from robur_opt.simulation.prescribed_flapping import mean_wing_loads
from robur_opt.simulation.ptera_comparison import THIN_SECTION

STRIPS = default_flight_model()
WAGNER = FlightModel(aerodynamics=WagnerStrips())
LAGGED = FlightModel(aerodynamics=LaggedStrips(0.005))
STALL = FlightModel(aerodynamics=DynamicStallStrips())


def theodorsen(k: float) -> complex:
    """Theodorsen's lift deficiency ``C(k) = H1(k) / (H1(k) + i H0(k))`` (Hankel functions of the second kind)."""
    return complex(hankel2(1, k) / (hankel2(1, k) + 1j * hankel2(0, k)))


@pytest.mark.parametrize("k", [0.05, 0.15, 0.3, 1.0])
def test_the_wagner_strip_answers_a_harmonic_angle_as_theodorsen(k: float) -> None:
    """A section pitching 1.15 deg about 1.7 deg (attached, linear), integrated by DOP853 until periodic:
    its lift's first harmonic over the quasi-steady lift's is Theodorsen's C(k) within Jones's fit (0.015
    at every k), and far from 1 (the lag is there: 0.1-0.5 off)."""
    ratio = pitching_section(WagnerStrips(), 0.03, 0.02, k).first_harmonic_ratio()
    exact = theodorsen(k)
    assert abs(ratio - exact) < 0.0145
    assert abs(ratio - 1.0) > 0.09
    jones = 1.0 - sum(a * 1j * k / (1j * k + b) for a, b in JONES_WAGNER)   # the fit's own closed form
    assert abs(ratio - jones) < 1e-6


def test_the_wagner_strip_gives_half_the_lift_at_once_after_a_step() -> None:
    """Wagner's function starts at 1/2: the states still at the old angle's equilibrium, the lift
    increment of a step in angle is half the quasi-steady one."""
    section = section_function(WagnerStrips(), 0.05, 10.0, 8.0, s4083())
    before = np.asarray(section(0.02, [0.0, 0.0])[2]).ravel()
    cl_before = float(section(0.02, before)[0])
    cl_after, cl_qs = (float(v) for v in (section(0.05, before)[0], section(0.05, before)[3]))
    assert cl_after - cl_before == pytest.approx(0.5 * (cl_qs - cl_before), rel=1e-7)   # the speed regularisation


def test_the_separation_lag_is_a_first_order_lag_of_the_static_weight() -> None:
    """Pitching 0.3 deg about an angle in the static stall: the lift's departure from the static
    polar is the closed form of a first-order lag with time constant k1 c / V, (1 / (1 + i omega tau) - 1)
    of the weight's part, to 1 %."""
    model = DynamicStallStrips()
    chord, speed = 0.05, 10.0
    section = section_function(model, chord, speed, 8.0, s4083())
    alpha_0 = 0.29   # where the static weight falls steeply
    k = 0.05
    response = pitching_section(model, alpha_0, 0.005, k, chord, speed)
    weight = [float(section(a, [0.0])[2]) for a in response.alpha]
    # d Cl / d weight at alpha_0 (the blend is linear in the weight)
    dcl_dweight = float(section(alpha_0, [1.0])[0] - section(alpha_0, [0.0])[0])
    omega, tau = 2 * speed * k / chord, model.separation_lag_chords * chord / speed
    phase = np.exp(-1j * omega * response.t[:-1])
    weight_harmonic = np.mean(np.array(weight[:-1]) * phase)
    departure = np.mean((response.lift_coefficient - response.static_lift_coefficient)[:-1] * phase)
    expected = dcl_dweight * weight_harmonic * (1.0 / (1.0 + 1j * omega * tau) - 1.0)
    assert abs(departure - expected) < 0.01 * abs(expected)
    assert abs(expected) > 0.1 * abs(np.mean(response.static_lift_coefficient[:-1] * phase))


def test_dynamic_stall_delays_the_stall_and_its_loop_closes_as_the_pitching_slows() -> None:
    """Pitching 8 deg about the static polar's maximum: the lift peaks above the static maximum, more so
    at higher k, is higher pitching up than down at the same angle (the loop's sense), and the loop
    narrows in proportion as k falls."""
    alphas = np.radians(np.linspace(0.0, 40.0, 801))
    section = section_function(DynamicStallStrips(), 0.05, 10.0, 8.0, s4083())
    static = np.array([float(section(a, [0.0])[3]) for a in alphas])
    peak_alpha, peak = alphas[static.argmax()], static.max()
    widths, peaks = [], []
    for k in (0.01, 0.02, 0.1):
        loop = pitching_section(DynamicStallStrips(), peak_alpha, np.radians(8.0), k)
        up, down = loop.lift_coefficient[0], loop.lift_coefficient[len(loop.t) // 2]   # both at peak_alpha
        assert up > peak > down
        peaks.append(loop.lift_coefficient.max())
        widths.append(np.max(np.abs(loop.lift_coefficient - loop.static_lift_coefficient)))
    assert peaks[0] < peaks[1] < peaks[2] and peaks[2] > 1.05 * peak
    assert widths[1] / widths[0] == pytest.approx(2.0, rel=0.1)


@pytest.mark.parametrize("model, rate_tolerance, tolerance", [(LAGGED, 1e-12, 1e-12), (WAGNER, 1e-10, 1e-11),
                                                              (STALL, 1e-10, 1e-11)],
                         ids=["lagged", "wagner", "dynamic_stall"])
def test_at_its_equilibrium_an_unsteady_model_is_the_strips_and_at_rest(model: FlightModel, rate_tolerance: float,
                                                                       tolerance: float) -> None:
    """At its states' equilibrium every stateful strips model is the strips model and its states rest
    (Jones's two states sum their parts and the stall's blend evaluates the polar again: a few ulps more)."""
    rng = np.random.default_rng(5 if model is LAGGED else 7)
    for _ in range(5):
        Q = np.concatenate([rng.normal(size=3), rng.uniform(-0.8, 0.8, 4)])
        Qd = np.concatenate([[10.0, 0.5, 0.2], 10 * rng.normal(size=4)])
        Qdd = 100 * rng.normal(size=7)
        rest = model.aero_equilibrium(Q=Q, Qdot=Qd, morphology=[0.2, 7.0], parameters=model.parameter_values)
        moving = model.inverse_dynamics(Q=Q, Qdot=Qd, Qddot=Qdd, morphology=[0.2, 7.0],
                                        parameters=model.parameter_values, aero_state=rest["aero_state"])
        strips = STRIPS.inverse_dynamics(Q=Q, Qdot=Qd, Qddot=Qdd, morphology=[0.2, 7.0],
                                         parameters=STRIPS.parameter_values)
        np.testing.assert_allclose(np.asarray(moving["aero_state_rate"]), 0.0, atol=rate_tolerance)
        for name in ("body_reaction", "joint_torque"):
            np.testing.assert_allclose(np.asarray(moving[name]), np.asarray(strips[name]), rtol=tolerance,
                                       atol=tolerance)


@pytest.mark.parametrize("model", [WAGNER, STALL], ids=["wagner", "dynamic_stall"])
def test_an_unsteady_model_takes_no_energy_from_the_air(model: FlightModel) -> None:
    """Passivity at random states and motions: the air's power on the vehicle is never positive (Wagner's:
    the strips' exactly, its lift perpendicular to the wind; the dynamic stall's attached weights in [0, 1])."""
    q, qd, m = ca.SX.sym("q", 7), ca.SX.sym("qd", 7), ca.SX.sym("m", 2)
    x = ca.SX.sym("x", model.n_aero_states)
    terms, strips = model.aero_terms(q, qd, m, aero_state=x), STRIPS.aero_terms(q, qd, m)
    power = ca.Function("p", [q, qd, m, x], [ca.dot(2 * terms.wing + terms.tail + terms.fuselage, qd),
                                             ca.dot(2 * strips.wing + strips.tail + strips.fuselage, qd)])
    rng = np.random.default_rng(8)
    for _ in range(300):
        state = np.concatenate([rng.normal(size=3), rng.uniform(-1, 1, 4)])
        rates = np.concatenate([rng.uniform(-5, 15, 3), 30 * rng.normal(size=4)])
        states = (rng.normal(0.0, 2.0, model.n_aero_states) if model is WAGNER
                  else rng.uniform(0.0, 1.0, model.n_aero_states))
        p_model, p_strips = (float(v) for v in power(state, rates, [0.2, 7.0], states))
        assert p_model <= 1e-9
        if model is WAGNER:
            assert abs(p_model - p_strips) <= 1e-9 * max(1.0, abs(p_strips))


@pytest.mark.parametrize("model, low, high", [(WAGNER, 1.0, 1.2), (STALL, 0.98, 1.02)],
                         ids=["wagner", "dynamic_stall"])
def test_an_unsteady_periodic_optimum_is_solved_and_verified(model: FlightModel, low: float, high: float) -> None:
    """Free flight at 10 m/s, N = 12: the states are periodic with the body and the DOP853 re-simulation
    verifies the answer.  Against the strips' own optimum: Wagner's lag costs power (the beat's lift
    comes at |C(k)| of about 0.9 and late, at k near 0.07: measured +10.6 %); the dynamic stall's optimum
    is the strips' within 2 % (its strips stay below the static stall but for a little: -0.4 %)."""
    seed = default_seed(STRIPS, 10.0)
    _, strips = solve_wingbeat(STRIPS, FlightOCPSettings(10.0), Collocation(12), seed, IpoptSettings(compile="cached"))
    solution, record = solve_wingbeat(model, FlightOCPSettings(10.0), Collocation(12), seed,
                                      IpoptSettings(compile="never"))
    assert record["converged"] and record["verification"]["passed"], record["verification"]
    assert record["aerodynamics"]["model"] == model.aerodynamics.name
    series = solution.dense["aero_state"]
    np.testing.assert_allclose(series[-1], series[0], atol=1e-6 * np.max(np.abs(series)))
    ratio = record["specific_power_W_per_kg"] / strips["specific_power_W_per_kg"]
    assert low < ratio < high


def test_wagners_lag_lowers_a_flapping_wings_thrust_and_power_and_its_states_settle() -> None:
    """A rigid thin wing flapping +-20 deg at 4 Hz, 10 m/s (k 0.126; benchmarks/ptera_unsteady.py): with the
    lag, the beat's lift comes at |C(k)| below 1 and late, so the mean thrust and the motion power fall
    below the quasi-steady strips' (measured 0.77x and 0.81x); the states' periodic response is settled
    (eight settling periods instead of four change the means by under 1e-4)."""
    strips = mean_wing_loads(FlightModel(aerodynamics=QuasiSteadyStrips(), airfoil=THIN_SECTION), 0.1, 10.0, 4.0,
                             np.radians(20.0), 10.0)
    wagner_model = FlightModel(aerodynamics=WagnerStrips(), airfoil=THIN_SECTION)
    wagner = mean_wing_loads(wagner_model, 0.1, 10.0, 4.0, np.radians(20.0), 10.0)
    assert 0.5 * strips.thrust_N < wagner.thrust_N < 0.95 * strips.thrust_N
    assert 0.5 * strips.motion_power_W < wagner.motion_power_W < 0.95 * strips.motion_power_W
    settle = aero_states.SETTLE_PERIODS
    try:
        aero_states.SETTLE_PERIODS = 2 * settle
        longer = mean_wing_loads(wagner_model, 0.1, 10.0, 4.0, np.radians(20.0), 10.0)
    finally:
        aero_states.SETTLE_PERIODS = settle
    assert longer.thrust_N == pytest.approx(wagner.thrust_N, rel=1e-4)
    assert longer.motion_power_W == pytest.approx(wagner.motion_power_W, rel=1e-4)
