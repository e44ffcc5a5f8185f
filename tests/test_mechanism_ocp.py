"""The mechanism-in-the-loop OCP: its assembled Hessian, a converged solve that meets the motor limits on
re-simulation, and what the mechanism costs against free joints."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robur_opt.cli.main import main
from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_flight import MechanismFlightOCP, MechanismSettings
from robur_opt.ocp.mechanism_run import solve_mechanism_wingbeat
from robur_opt.ocp.periodic_flight import FlightOCPSettings
from robur_opt.ocp.seed import default_seed

MODEL = default_flight_model()


def test_assembled_derivatives_with_between_point_checks_equal_the_interval_derivatives(interval_derivatives):
    """Point Hessians and Jacobians plus the between-point limit checks (mapped through the interpolation)
    equal CasADi's Hessian of the whole interval's Lagrangian and its Jacobian."""
    ocp = MechanismFlightOCP(MODEL, FlightOCPSettings(10.0), Collocation(4, 3, "radau"), default_seed(MODEL, 10.0),
                             MechanismSettings(front_crank="oscillating", rear_crank="oscillating"))
    values = interval_derivatives(ocp.build()[0])
    for name in ("hessian", "jacobian"):
        expected = values[f"direct_{name}"]
        np.testing.assert_allclose(values[name], expected, rtol=1e-9, atol=1e-10 * np.max(np.abs(expected)))


@pytest.fixture(scope="module")
def mechanism_solution(tmp_path_factory):
    out = tmp_path_factory.mktemp("mechanism")
    solution, record = solve_mechanism_wingbeat(MODEL, FlightOCPSettings(10.0), Collocation(12, 3, "radau"),
                                                default_seed(MODEL, 10.0), out=out,
                                                front_modes=("oscillating",), rear_modes=("oscillating",))
    return solution, record, out


def test_mechanism_in_the_loop_converges_and_meets_its_limits_on_resimulation(mechanism_solution):
    solution, record, out = mechanism_solution
    assert record["converged"], record["status"]
    verification = record["verification"]
    assert verification["passed"], verification
    limits = verification["motor_limits"]
    for key in ("max_current_to_limit", "max_speed_to_limit", "max_electrical_power_to_limit"):
        assert limits[key] <= 1.0, (key, limits[key])
    assert limits["min_motor_jacobian"] >= 0.05 * 0.99
    # the dense series honour the limits too (conservative current, as in the OCP)
    motor = solution.ocp.motor
    assert np.max(np.abs(solution.dense["motor_current_A"])) <= motor.max_current_A
    saved = json.loads((out / "solution.json").read_text())
    assert saved["mechanism_in_the_loop"]["crank_modes"] == {"front": "oscillating", "rear": "oscillating"}
    assert (out / "free_joints" / "solution.json").exists()


def test_mechanism_cost_is_reported_against_the_free_joint_optimum(mechanism_solution):
    solution, record, _ = mechanism_solution
    cost = record["mechanism_cost"]
    assert cost["free_joint_converged"]
    # electrical power (no regeneration) covers at least the net mechanical power the motors deliver, and
    # the free-joint optimum (no mechanism, no motor losses) needs less
    s = solution.dense["t"] / solution.period_s
    wing = solution.dense["tau"][:, :2] * solution.dense["qdot"][:, :2]
    net_driven_power = 2 * np.trapezoid(wing.sum(axis=1), s)
    assert solution.mean_power_W >= net_driven_power
    assert cost["mechanism_electrical_specific_power_W_per_kg"] > cost["free_joint_mechanical_specific_power_W_per_kg"]
    assert cost["electrical_over_free_joint_mechanical"] > 1.0


def test_mechanism_option_rejects_wind_tunnel(tmp_path, capsys):
    assert main(["solve", "--speed", "10", "--mechanism", "--wind-tunnel", "--out", str(tmp_path)]) == 2
    assert "--mechanism is a free-flight problem" in capsys.readouterr().err
    assert not (tmp_path / "solution.json").exists()


def test_export_of_a_mechanism_solution_uses_its_own_crank_inputs(mechanism_solution, tmp_path):
    """The exported motor angles are the optimised ones (not a new inverse kinematics), and the feasibility
    report agrees with the re-simulation: no refusal."""
    solution, _, out = mechanism_solution
    csv_path = tmp_path / "motors.csv"
    assert main(["export", str(out), "--rate", "400", "--out", str(csv_path)]) == 0
    sidecar = json.loads(csv_path.with_suffix(".json").read_text())
    assert sidecar["feasibility"]["feasible"]
    assert sidecar["source"]["crank_inputs"].startswith("the solution's own")
    data = np.genfromtxt(csv_path, delimiter=",", names=True)
    t = solution.dense["t"]
    for k, name in enumerate(("u1_rad", "u2_rad", "u3_rad", "u4_rad")):
        expected = np.interp(data["t_s"], t, solution.dense["motor_angle_rad"][:, k])
        np.testing.assert_allclose(data[name], expected, atol=2e-3)
