"""The beat-to-beat feedback closing the body's loop: the input matrix predicts a modulated beat, the LQR's
gains make every non-cyclic multiplier (altitude's included) lie inside the unit circle, the closed-loop
multipliers predict a re-simulated ten-beat closed loop from any small disturbance, zero gains give the
open loop back (altitude neutral, never called stable), and bad gains get one line."""

from __future__ import annotations

import numpy as np
import pytest

from robur_opt.control.beat_to_beat import (
    JOINTS, BeatToBeatSettings, beat_to_beat_stability, closed_loop_beats, input_matrix, lqr_gains,
)
from robur_opt.errors import UserInputError
from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.resimulation import BodyResimulation, beat_bump
from robur_opt.ocp.run import solve_wingbeat
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings
from robur_opt.ocp.stability import monodromy, state_names

MODEL = default_flight_model()


@pytest.fixture(scope="module")
def answer():
    solution, record = solve_wingbeat(MODEL, FlightOCPSettings(10.0), Collocation(20), default_seed(MODEL, 10.0),
                                      IpoptSettings(compile="cached"), stability=True)
    assert record["verification"]["passed"]
    return solution, record


def test_the_bump_starts_and_ends_the_beat_at_rest_and_its_derivatives_are_its_own():
    period, phases = 0.4, np.linspace(0.0, 1.0, 201)
    bump, rate, acceleration = beat_bump(phases, period)
    assert bump[0] == bump[-1] == 0.0 and abs(rate[0]) < 1e-12 and abs(rate[-1]) < 1e-12
    t = phases * period
    np.testing.assert_allclose(rate[1:-1], np.gradient(bump, t)[1:-1], atol=2e-3 * np.max(rate))
    np.testing.assert_allclose(acceleration[1:-1], np.gradient(rate, t)[1:-1], atol=2e-3 * np.max(acceleration))


def test_the_input_matrix_predicts_a_beat_modulated_in_every_joint(answer):
    solution, _ = answer
    body = BodyResimulation(solution)
    y0 = body.start_state()
    B = input_matrix(body, y0)
    u = 1e-4 * np.array([1.0, -0.6, 0.4, 0.8])
    change = body.period_map(y0, 1, u[None, :]) - body.period_map(y0)
    np.testing.assert_allclose(change, B @ u, atol=2e-3 * np.linalg.norm(B @ u))


def test_the_lqr_closes_the_loop_and_holds_altitude(answer):
    solution, record = answer
    open_loop, closed = record["stability"], record["stability"]["closed_loop"]
    assert closed["computed"] and closed["gains_source"].startswith("discrete LQR")
    assert [m["moves"] for m in closed["multipliers"] if m["cyclic"]] == [["x"]]   # z is held now
    others = [m["modulus"] for m in closed["multipliers"] if not m["cyclic"]]
    assert len(others) == len(state_names(solution)) - 1
    assert closed["stable"] and max(others) == pytest.approx(closed["spectral_radius"], rel=1e-12)
    assert closed["spectral_radius"] < 1.0
    assert closed["spectral_radius"] < open_loop["spectral_radius"]
    # the record's own re-simulated check: ten closed-loop beats along the slowest mode, as predicted
    assert closed["check"]["relative_error"] < 0.01 and closed["check"]["peak_command_rad"] < 1e-3


def test_the_closed_loop_multipliers_predict_ten_re_simulated_beats_from_any_disturbance(answer):
    solution, record = answer
    closed = record["stability"]["closed_loop"]
    names = state_names(solution)
    rows = [names.index(n) for n in closed["feedback_states"]]
    gains = np.array(closed["gains"])
    matrix, y0 = monodromy(solution)
    body = BodyResimulation(solution)
    map_ = matrix.copy()
    map_[:, rows] -= input_matrix(body, y0) @ gains
    rng = np.random.default_rng(5)
    disturbance = 1e-4 * rng.normal(size=len(y0))
    orbit = [y0]
    for _ in range(10):
        orbit.append(body.period_map(orbit[-1]))
    states, commands = closed_loop_beats(body, y0 + disturbance, np.array(orbit[:-1]), gains, rows)
    predicted = np.linalg.matrix_power(map_, 10) @ disturbance
    measured = states[-1] - orbit[-1]
    np.testing.assert_allclose(measured[rows], predicted[rows], atol=0.02 * np.max(np.abs(disturbance)))
    assert commands.shape == (10, len(JOINTS))
    # and it did decay at least as the spectral radius allows (with the eigenvectors' spread)
    assert np.linalg.norm(measured[rows]) < 0.5 * np.linalg.norm(disturbance[rows])


def test_zero_gains_give_the_open_loop_back_with_altitude_neutral(answer):
    solution, record = answer
    feedback = len(state_names(solution)) - 1
    zero = beat_to_beat_stability(solution, gains=np.zeros((len(JOINTS), feedback)))
    assert zero["computed"] and zero["gains_source"] == "given"
    moduli = sorted(m["modulus"] for m in zero["multipliers"] if not m["cyclic"])
    open_moduli = sorted(m["modulus"] for m in record["stability"]["multipliers"])   # x's and z's 1 included
    np.testing.assert_allclose(moduli, open_moduli[:-1], atol=1e-6)
    assert zero["stable"] is False   # altitude's multiplier is 1: neutral, not stable


def test_the_lqr_gains_are_the_least_cost_stabilising_ones():
    """Against the cost of any nearby gains: ``trace X`` with ``X = (A - BK)' X (A - BK) + Q + K'RK``."""
    from scipy.linalg import solve_discrete_lyapunov

    rng = np.random.default_rng(2)
    A, B = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    Q, R = np.eye(4), 0.5 * np.eye(2)
    K = lqr_gains(A, B, Q, R)
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0

    def cost(gains):
        closed = A - B @ gains
        return np.trace(solve_discrete_lyapunov(closed.T, Q + gains.T @ R @ gains))

    best = cost(K)
    for _ in range(20):
        assert cost(K + 1e-3 * rng.normal(size=K.shape)) > best


def test_bad_gains_or_weights_get_one_line(answer):
    solution, _ = answer
    with pytest.raises(UserInputError, match="gains: a finite 4 x"):
        beat_to_beat_stability(solution, gains=np.zeros((2, 3)))
    with pytest.raises(UserInputError, match="joint_scale_rad"):
        BeatToBeatSettings(joint_scale_rad=-1.0)
