"""The mechanism-in-the-loop OCP: its assembled Hessian, a converged solve that meets the motor limits on
re-simulation, and what the mechanism costs against free joints."""

from __future__ import annotations

import dataclasses
import json
import logging

import numpy as np
import pytest

from robur_opt.runtime import lane_maps
from robur_opt.cli.main import main
from robur_opt.models.dynamics import default_flight_model
from robur_opt.models.motor import BrushlessMotor
from robur_opt.ocp.beat import CollocatedBeat
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_report import what_widens
from robur_opt.ocp.mechanism_settings import MechanismSettings
from robur_opt.ocp.modes.mechanism import MechanismDrive
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
from robur_opt.ocp.seed import default_seed

MODEL = default_flight_model()


def test_assembled_derivatives_with_between_point_checks_equal_the_interval_derivatives(interval_derivatives):
    """Point Hessians and Jacobians plus the between-point limit checks (mapped through the interpolation)
    equal CasADi's Hessian of the whole interval's Lagrangian and its Jacobian."""
    mode = MechanismDrive(MODEL, FlightOCPSettings(10.0), default_seed(MODEL, 10.0),
                          MechanismSettings(front_crank="oscillating", rear_crank="oscillating"))
    ocp = PeriodicFlightOCP.of(mode, Collocation(4, 3, "radau"))
    problem = ocp.build()[0]
    values = interval_derivatives(problem)
    for name in ("hessian", "jacobian"):
        expected = values[f"direct_{name}"]
        np.testing.assert_allclose(values[name], expected, rtol=1e-9, atol=1e-10 * np.max(np.abs(expected)))
    # the check's Hessian is its upper triangle, small enough a work array for the compiled lane code
    check_hessian = problem.local_blocks[0].hessian.find_function("collocation_check_hess")
    assert check_hessian.sparsity_out(0).is_triu() and lane_maps.fits_in_lanes(check_hessian)


@pytest.fixture(scope="module")
def mechanism_solution(demo_folder):
    """The demo's mechanism-in-the-loop answer (N = 12, both cranks oscillating, from the demo's free-joint
    optimum): its dense series, its record and its folder."""
    out = demo_folder / "mechanism"
    with np.load(out / "trajectory.npz") as data:
        dense = dict(data)
    return dense, json.loads((out / "solution.json").read_text()), out


def test_mechanism_in_the_loop_converges_and_meets_its_limits_on_resimulation(mechanism_solution):
    dense, record, out = mechanism_solution
    assert record["converged"], record["status"]
    verification = record["verification"]
    assert verification["passed"], verification
    limits = verification["motor_limits"]
    for key in ("max_current_to_limit", "max_speed_to_limit", "max_electrical_power_to_limit"):
        assert limits[key] <= 1.0, (key, limits[key])
    assert limits["min_motor_jacobian"] >= 0.05 * 0.99
    # the dense series honour the limits too (conservative current, as in the OCP)
    motor = BrushlessMotor.from_config()
    assert np.max(np.abs(dense["motor_current_A"])) <= motor.max_current_A
    saved = record
    assert saved["mechanism_in_the_loop"]["crank_modes"] == {"front": "oscillating", "rear": "oscillating"}
    # output contract: the drive the optimiser chose, what binds, the electrical figure
    low, high = BrushlessMotor.from_config().gear_ratio_range
    for name in ("front", "rear"):
        drive = saved["drive"][name]
        assert set(drive) >= {"gear_ratio", "a_m", "b_m", "L_m", "crank_mode"}
        assert low * (1 - 1e-6) <= drive["gear_ratio"] <= high * (1 + 1e-6)   # IPOPT relaxes bounds by 1e-8
        assert drive["crank_mode"] == "oscillating"
    assert isinstance(saved["binding_limits"], list) and saved["motor"] == "embedded motor.toml"
    for limit in saved["binding_limits"]:   # each binding limit is told with what sets it, none by the fallback
        assert what_widens(limit).startswith(limit + ": ") and "a limit of the mechanism" not in what_widens(limit)
    assert saved["electrical_specific_power_W_per_kg"] == pytest.approx(saved["specific_power_W_per_kg"])


def test_mechanism_cost_is_reported_against_the_free_joint_optimum(mechanism_solution):
    dense, record, _ = mechanism_solution
    cost = record["mechanism_cost"]
    assert cost["free_joint_converged"]
    # electrical power (no regeneration) covers at least the net mechanical power the motors deliver, and
    # the free-joint optimum (no mechanism, no motor losses) needs less
    s = dense["t"] / record["period_s"]
    wing = dense["tau"][:, :2] * dense["qdot"][:, :2]
    net_driven_power = 2 * np.trapezoid(wing.sum(axis=1), s)
    assert record["mean_power_W"] >= net_driven_power
    assert cost["mechanism_electrical_specific_power_W_per_kg"] > cost["free_joint_mechanical_specific_power_W_per_kg"]
    assert cost["electrical_over_free_joint_mechanical"] > 1.0


def test_joints_at_one_point_are_the_mapped_joints_bit_for_bit():
    """A re-simulation's right-hand side asks for the joints one point at a time, through the compiled drive
    kinematics called directly; they equal the mapped Function's (what the dense series use) to the last
    bit, at points inside intervals and on their boundaries."""
    mode = MechanismDrive(MODEL, FlightOCPSettings(10.0), default_seed(MODEL, 10.0),
                          MechanismSettings(front_crank="oscillating", rear_crank="revolving"))
    transcription = Collocation(4, 3, "radau")
    nx, nu, _ = mode.sizes()
    rng = np.random.default_rng(4)
    beat = CollocatedBeat(transcription, 0.5, np.array([0.05, 0.6]), 0.0, 0.3 * rng.normal(size=(4, nx)),
                          0.3 * rng.normal(size=(4, 3, nx)), np.zeros((4, 3, nu)))
    s = np.concatenate([rng.uniform(0.0, 1.0, 7), [0.0, 0.25, 0.5, 1.0]])
    together = mode.coordinates(beat, s)
    for i, point in enumerate(s):
        for one, many in zip(mode.coordinates(beat, np.array([point])), together):
            np.testing.assert_array_equal(one[0], many[i])


def test_mechanism_option_rejects_wind_tunnel(tmp_path, capsys):
    assert main(["solve", "--speed", "10", "--mechanism", "--wind-tunnel", "--out", str(tmp_path)]) == 2
    assert "--mechanism is a free-flight problem" in capsys.readouterr().err
    assert not (tmp_path / "solution.json").exists()


def test_export_of_a_mechanism_solution_uses_its_own_crank_inputs(mechanism_solution, tmp_path):
    """The exported motor angles are the optimised ones (not a new inverse kinematics), and the feasibility
    report agrees with the re-simulation: no refusal."""
    dense, _, out = mechanism_solution
    csv_path = tmp_path / "motors.csv"
    assert main(["export", str(out), "--rate", "400", "--out", str(csv_path)]) == 0
    sidecar = json.loads(csv_path.with_suffix(".json").read_text())
    assert sidecar["feasibility"]["feasible"]
    assert sidecar["source"]["crank_inputs"].startswith("the solution's own")
    data = np.genfromtxt(csv_path, delimiter=",", names=True)
    t = dense["t"]
    for k, name in enumerate(("u1_rad", "u2_rad", "u3_rad", "u4_rad")):
        expected = np.interp(data["t_s"], t, dense["motor_angle_rad"][:, k])
        np.testing.assert_allclose(data[name], expected, atol=2e-3)


@pytest.mark.parametrize("rate_Hz", [250.0, 1000.0, 2500.0])
def test_export_and_verification_run_one_feasibility_check(mechanism_solution, tmp_path, rate_Hz):
    """Verification and export run the same check (motor_feasibility) on the same motion: the verified answer
    exports at any rate, the export's worst current, speed and power (sampled from the decoded motion) never
    exceed what the verification found along it, and they come within the sampling of it (first order in
    the sample interval: the current and the electrical power peak at corners; on the demo's answer here
    7.4, 3.7, 0.9 and 0.4 % below at 250, 500, 1000 and 2500 Hz, so the bound is 20 / rate); the sidecar
    carries the solve's drive."""
    _, record, out = mechanism_solution
    assert record["verification"]["passed"]
    csv_path = tmp_path / "motors.csv"
    assert main(["export", str(out), "--rate", str(rate_Hz), "--out", str(csv_path)]) == 0
    sidecar = json.loads(csv_path.with_suffix(".json").read_text())
    assert sidecar["drive"] == record["drive"]
    # the report names both linkage conditions and every motor limit with its worst point and margin
    for mechanism in sidecar["feasibility"]["mechanisms"].values():
        for key in ("rod_condition_for_half_phases_used", "min_sqrt_argument_margin", "min_lever_margin",
                    "min_motor_jacobian_margin"):
            assert {"margin", "t_s"} <= set(mechanism[key]) and mechanism[key]["margin"] > 0, key
    for limits in sidecar["feasibility"]["motors"].values():
        for kind in ("current", "speed", "electrical_power"):
            assert {"worst", "limit", "margin", "t_s"} <= set(limits[kind]) and limits[kind]["margin"] > 0
    verified = record["verification"]["motor_limits"]
    decoded = record["mechanism_in_the_loop"]["dense_grid"]
    motors = sidecar["feasibility"]["motors"].values()
    for kind, key in (("current", "max_current_to_limit"), ("speed", "max_speed_to_limit"),
                      ("electrical_power", "max_electrical_power_to_limit")):
        exported = max(m[kind]["worst"] / m[kind]["limit"] for m in motors)
        assert exported <= verified[key] * (1 + 1e-3), (kind, exported, verified[key])
        assert exported >= decoded[key] * (1 - 20.0 / rate_Hz), (kind, exported, decoded[key])


def test_export_refuses_a_mechanism_solution_with_another_motor(mechanism_solution, tmp_path, capsys):
    """The limits of a mechanism solve were verified for its motor: another motor file is refused, --force
    or not (solve again with that motor)."""
    _, _, out = mechanism_solution
    motor = tmp_path / "motor.toml"
    values = BrushlessMotor.from_config().as_dict() | {"max_current_A": 3.0}
    motor.write_text("\n".join(f"{k} = {v!r}" for k, v in values.items()) + "\n")
    for extra in ([], ["--force"]):
        code = main(["export", str(out), "--motor", str(motor), "--out", str(tmp_path / "m.csv"), *extra])
        assert code == 7
        assert "optimised for another motor" in capsys.readouterr().err
    assert not (tmp_path / "m.csv").exists()


def test_crank_mode_rounds_put_oscillating_front_cranks_first():
    from robur_opt.ocp.mechanism_run import crank_mode_rounds
    both = ("revolving", "oscillating")
    assert crank_mode_rounds(both, both) == [[("oscillating", "revolving"), ("oscillating", "oscillating")],
                                             [("revolving", "revolving"), ("revolving", "oscillating")]]
    assert crank_mode_rounds(("revolving",), both) == [[("revolving", "revolving"), ("revolving", "oscillating")]]
    assert crank_mode_rounds(("oscillating",), ("revolving",)) == [[("oscillating", "revolving")]]


def test_a_combination_its_start_cannot_make_starts_from_the_next(caplog):
    """A start whose dihedral stroke no crank can make (80 degrees either side) is passed over, with one line
    naming the combination, for the next start (the free-joint optimum's place)."""
    from robur_opt.ocp.mechanism_run import MechanismStart, _first_that_starts

    model, settings = default_flight_model(), FlightOCPSettings(10.0)
    seed = default_seed(model, 10.0)
    plain = MechanismDrive(model, settings, seed, MechanismSettings(front_crank="revolving"))

    def too_wide(s):
        Q, Qd, Qdd = plain.seed_coordinates(s)
        Q[:, 3] = np.radians(80.0) * np.sin(2 * np.pi * s)
        return Q, Qd, Qdd

    wide = MechanismStart(dataclasses.replace(seed, source="wide stroke"), too_wide, np.array([40.0, 6.0]))
    fallback = MechanismStart(seed, None, None)
    with caplog.at_level(logging.INFO, logger="robur_opt.ocp.mechanism_run"):
        mode = _first_that_starts(model, settings, MechanismSettings(front_crank="revolving"), [wide, fallback])
    assert mode is not None and mode.seed.source == seed.source
    assert [r.getMessage() for r in caplog.records if "cannot start from the wide stroke" in r.getMessage()]
    np.testing.assert_array_equal(mode.parameters()["gear_ratios"][2], mode.motor.gear_ratio)   # the motor's own
    assert _first_that_starts(model, settings, MechanismSettings(front_crank="revolving"), [wide]) is None


def test_revolving_front_cranks_start_from_the_best_oscillating_answer():
    """N = 8, front revolving or oscillating, rear oscillating: the oscillating front is solved first from the
    free-joint optimum, the revolving one from that answer's wingbeat and gear ratios; the kept answer is the
    best converged and verified of the two."""
    from robur_opt.ocp.mechanism_run import solve_mechanism_wingbeat

    model, settings = default_flight_model(), FlightOCPSettings(10.0)
    lines = []
    solution, record = solve_mechanism_wingbeat(model, settings, Collocation(8, 3, "radau"), default_seed(model, 10.0),
                                                front_modes=("revolving", "oscillating"), rear_modes=("oscillating",),
                                                progress=lines.append, records=False)
    combinations = {(c["front"], c["rear"]): c for c in record["mechanism_cost"]["combinations"]}
    oscillating, revolving = combinations["oscillating", "oscillating"], combinations["revolving", "oscillating"]
    assert oscillating["started_from"] == "free-joint optimum"
    assert revolving["started_from"] == "oscillating/oscillating mechanism answer"
    assert list(combinations) == [("revolving", "oscillating"), ("oscillating", "oscillating")]   # as asked for
    assert "oscillating, rear oscillating (1 of 2 done, from the free-joint optimum)" in lines[1]
    assert "revolving, rear oscillating (2 of 2 done, from the oscillating/oscillating mechanism answer)" in lines[2]
    candidates = [c for c in combinations.values() if c["verified"]]
    assert candidates and record["specific_power_W_per_kg"] == min(c["specific_power_W_per_kg"] for c in candidates)


def test_the_retry_grid_is_another_grid_of_the_same_scheme():
    from robur_opt.ocp.mechanism_run import retry_reference_grid

    assert [retry_reference_grid(Collocation(n, 3, "radau")).intervals for n in (25, 20, 12, 11, 8)] == \
        [12, 10, 6, 22, 16]
    assert retry_reference_grid(Collocation(30, 2, "legendre")) == Collocation(15, 2, "legendre")


def test_when_no_answer_from_the_free_joint_optimum_verifies_the_mechanism_starts_again_from_another(
        mechanism_verification_fails):
    """N = 8, both cranks oscillating: the answer started from the free-joint optimum is made to fail its
    verification; the combination is solved again from the free-joint optimum at N = 16, whose answer is
    re-simulated for real, verifies and is kept; the record lists both and says why."""
    from robur_opt.ocp import mechanism_run

    mechanism_verification_fails(lambda source: source == "free-joint optimum")
    model, settings, lines = default_flight_model(), FlightOCPSettings(10.0), []
    solution, record = mechanism_run.solve_mechanism_wingbeat(
        model, settings, Collocation(8, 3, "radau"), default_seed(model, 10.0), front_modes=("oscillating",),
        rear_modes=("oscillating",), progress=lines.append, records=False)
    combinations = record["mechanism_cost"]["combinations"]
    assert [c["started_from"] for c in combinations] == ["free-joint optimum", "free-joint optimum at N = 16"]
    assert combinations[0]["why_not_verified"] == ["made to fail by the test"]
    assert combinations[1]["verified"] and record["verification"]["passed"]
    assert record["seed"]["source"] == "free-joint optimum at N = 16"
    assert record["specific_power_W_per_kg"] == combinations[1]["specific_power_W_per_kg"]
    retry = record["mechanism_cost"]["retry"]
    assert retry["reference_intervals"] == 16 and retry["kept_answer_from_retry"]
    assert retry["reference_status"] == "Solve_Succeeded"
    assert any("solving again from the free-joint optimum at N = 16" in line for line in lines)
    assert "(2 of 2 done, from the free-joint optimum at N = 16)" in lines[-1]
