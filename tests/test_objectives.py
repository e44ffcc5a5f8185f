"""Objectives declared by the problem: the default is today's problem exactly, the mechanical power is the
mode's own where the joints are driven directly, and the peak-current optimum has a lower peak current and a
higher mean power than the power optimum (each optimal for its own objective), both re-simulated."""

from __future__ import annotations

import numpy as np
import pytest

from robur_opt.errors import UserInputError
from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_run import free_joint_settings, solve_mechanism_wingbeat
from robur_opt.ocp.mechanism_settings import MechanismSettings
from robur_opt.ocp.modes.mechanism import MechanismDrive
from robur_opt.ocp.objectives import OBJECTIVES, objective_named
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
from robur_opt.ocp.seed import default_seed
from robur_opt.ocp.solver import IpoptSettings

MODEL = default_flight_model()
SEED = default_seed(MODEL, 10.0)


def test_an_unknown_objective_or_one_the_mode_cannot_give_is_refused_in_one_line() -> None:
    with pytest.raises(UserInputError, match="must be one of mean_power, mean_mechanical_power, peak_motor_current"):
        FlightOCPSettings(10.0, objective="peak_power")
    with pytest.raises(UserInputError, match="needs the motors' current"):
        PeriodicFlightOCP(MODEL, FlightOCPSettings(10.0, objective="peak_motor_current"), Collocation(3), SEED)
    assert free_joint_settings(FlightOCPSettings(10.0, objective="peak_motor_current")).objective == "mean_power"
    assert set(OBJECTIVES) == {"mean_power", "mean_mechanical_power", "peak_motor_current"}


@pytest.mark.parametrize("mode", [{}, {"wind_tunnel": True}, {"sinusoidal_joints": True}])
def test_the_mechanical_power_of_directly_driven_joints_is_the_modes_own_objective(mode: dict) -> None:
    """Where the joints are driven directly their mechanical power is the mode's power: the same interval
    Function and the same objective expression as the default."""
    built = []
    for objective in ("mean_power", "mean_mechanical_power"):
        ocp = PeriodicFlightOCP(MODEL, FlightOCPSettings(10.0, objective=objective, **mode), Collocation(3), SEED)
        problem, expression = ocp.build()
        built.append((problem.local_blocks[0].function.serialize(), str(expression)))
    assert built[0] == built[1]


def test_the_mechanisms_mechanical_power_integrand_is_the_motors_output_power_and_the_wrists() -> None:
    """With the mechanism the objective's own integrand is ``sum o+ + 2 sum (w+ + w-)`` at each point: checked
    on the guess, whose splits are the exact positive and negative parts."""
    mode = MechanismDrive(MODEL, FlightOCPSettings(10.0, objective="mean_mechanical_power"), SEED,
                          MechanismSettings(front_crank="oscillating", rear_crank="oscillating"))
    ocp = PeriodicFlightOCP.of(mode, Collocation(3, 3))
    parameters = ocp.parameters()
    model = mode.point_model(parameters)
    assert model.n_integrands == mode.n_integrands + 1 == mode.sizes()[2]
    s = np.linspace(0.0, 0.9, 7)
    x, u = mode.state_guess(s), mode.point_guess(s)
    P = np.concatenate([ocp.build()[0].w_guess[ocp.build()[0].position(name)] for name in parameters.names])
    U = mode.points
    for k in range(len(s)):
        integrands = np.asarray(model.function(x[k], u[k], s[k] / SEED.genes[2], P, model.constants)[2]).ravel()
        expected = np.sum(u[k][U["output_plus"]]) + 2.0 * np.sum(u[k][U["wrist_plus"]] + u[k][U["wrist_minus"]])
        assert integrands[-1] == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.fixture(scope="module")
def peak_and_power_answers() -> dict[str, tuple]:
    """The mechanism at 10 m/s, N = 12, both cranks oscillating, by mean power and by peak current."""
    answers = {}
    for objective in ("mean_power", "peak_motor_current"):
        answers[objective] = solve_mechanism_wingbeat(
            MODEL, FlightOCPSettings(10.0, objective=objective), Collocation(12), SEED, MechanismSettings(),
            IpoptSettings(compile="cached"), None, ("oscillating",), ("oscillating",), records=False)
    return answers


@pytest.mark.slow   # a mechanism solve in the virtual machine: 20-45 s (pytest -m slow)
def test_the_peak_current_optimum_trades_power_for_current(peak_and_power_answers) -> None:
    power_solution, power_record = peak_and_power_answers["mean_power"]
    peak_solution, peak_record = peak_and_power_answers["peak_motor_current"]
    for record in (power_record, peak_record):
        assert record["converged"] and record["verification"]["passed"], record["verification"]
    assert peak_record["objective_name"] == "peak_motor_current" and peak_record["objective_unit"] == "A"
    peak_current = {name: np.max(np.abs(s.dense["motor_current_A"])) for name, s in
                    (("power", power_solution), ("peak", peak_solution))}
    # each optimum is best at its own objective: the peak optimum's peak current is lower, its power higher
    assert peak_current["peak"] < 0.8 * peak_current["power"]
    assert peak_record["specific_power_W_per_kg"] > power_record["specific_power_W_per_kg"]
    # the peak variable is the largest current at the collocation points (the bound is active): within the
    # dense series' largest, which also sees between the points
    assert peak_record["objective_value"] <= peak_current["peak"] * (1 + 1e-6)
    assert peak_record["objective_value"] >= 0.9 * peak_current["peak"]
    # re-simulated, the motors stay within their limits
    assert peak_record["verification"]["motor_limits"]["max_current_to_limit"] <= 1.0
    assert objective_named("peak_motor_current").unit == "A"
