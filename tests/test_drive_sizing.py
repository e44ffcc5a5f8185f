"""The gear ratios the mechanism-in-the-loop OCP chooses against a brute-force scan of fixed ratios."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robur_opt.models.dynamics import default_flight_model
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.mechanism_settings import MechanismSettings
from robur_opt.ocp.modes.mechanism import MechanismDrive
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
from robur_opt.ocp.run import solve_ocp
from robur_opt.ocp.seed import default_seed

SCAN_STEP = 0.15   # relative step of the scan either side of the chosen ratio


MODEL = default_flight_model()
SETTINGS, SMALL = FlightOCPSettings(10.0), Collocation(6, 3, "radau")
OSCILLATING = MechanismSettings(front_crank="oscillating", rear_crank="oscillating")


@pytest.fixture(scope="module")
def seed():
    return default_seed(MODEL, 10.0)   # solves start from the seed sinusoid (sharing the derived interval functions)


def test_optimised_front_gear_ratio_beats_a_scan_of_fixed_ratios(seed):
    """On a small problem (N = 6, both cranks oscillating) the front ratio the OCP chooses gives less
    electrical power than the same problem with the front ratio fixed one scan step below or above it (the
    rear ratio held at its chosen value, each fixed-ratio problem started from the optimum with its
    multipliers): the scan's best lies within one step of the OCP's choice.  A choice at a bound of the
    range is reported among the binding limits."""
    model, settings, transcription, chosen = MODEL, SETTINGS, SMALL, OSCILLATING
    optimum, record = solve_ocp(PeriodicFlightOCP.of(MechanismDrive(model, settings, seed, chosen), transcription),
                                verify_solution=False)
    assert record["converged"], record["status"]
    front, rear = optimum.design["gear_ratios"]
    low, high = chosen.motor.gear_ratio_range
    assert low * (1 - 1e-6) <= min(front, rear) and max(front, rear) <= high * (1 + 1e-6)
    at_bound = [f"front gear ratio at its {b} bound {v:g}" for b, v in (("lower", low), ("upper", high))
                if abs(front - v) <= 1e-3 * v]
    assert set(at_bound) <= set(record["binding_limits"])
    warm = {"w": optimum.result.w, "lam_g": optimum.result.lam_g, "lam_x": optimum.result.lam_x}
    scanned = []
    for factor in (1 - SCAN_STEP, 1 + SCAN_STEP):
        fixed = dataclasses.replace(chosen, gear_ratio_bounds={"front": (front * factor,) * 2, "rear": (rear, rear)})
        ocp = PeriodicFlightOCP.of(MechanismDrive(model, settings, seed, fixed), transcription)
        _, fixed_record = solve_ocp(ocp, warm_start=warm, verify_solution=False)
        assert fixed_record["converged"], (factor, fixed_record["status"])
        scanned.append(fixed_record["mean_power_W"])
    assert record["mean_power_W"] <= min(scanned) * (1 + 1e-6), (record["mean_power_W"], scanned)
    assert optimum.mean_power_W == pytest.approx(record["mean_power_W"])


def test_a_revolving_crank_answer_verifies_with_its_peak_current_under_the_limit_along_the_motion():
    """Revolving front crank, oscillating rear (N = 12, from the seed sinusoid): converged and verified, the
    verified peak current under the limit, and the exact peak on a grid ten times finer than the decoded one
    (torques by the inverse dynamics there) under the limit too and no more than 1 % above the verified one:
    the limits hold along the motion, not only where they were checked."""
    model = default_flight_model()
    settings = FlightOCPSettings(10.0)
    mechanism = MechanismSettings(front_crank="revolving", rear_crank="oscillating")
    ocp = PeriodicFlightOCP.of(MechanismDrive(model, settings, default_seed(model, 10.0), mechanism),
                               Collocation(12, 3, "radau"))
    solution, record = solve_ocp(ocp)
    assert record["converged"] and record["verification"]["passed"], record["verification"]
    assert record["drive"]["front"]["crank_mode"] == "revolving"
    assert record["mechanism_in_the_loop"]["crank_turns_per_beat"]["front"] in (-1.0, 1.0)
    verified = record["verification"]["motor_limits"]["max_current_to_limit"]
    assert verified <= 1.0
    fine = np.linspace(0.0, 1.0, 10 * len(solution.dense["t"]))
    Q, Qd, Qdd = solution.coordinates(fine)
    tau = np.asarray(model.inverse_dynamics.map(len(fine))(Q=Q.T, Qdot=Qd.T, Qddot=Qdd.T, morphology=solution.morphology,
                                                           parameters=model.parameter_values)["joint_torque"]).T
    report = ocp.mode.drive_feasibility(solution.beat, fine, tau).report
    exact = max(m["current"]["worst"] / m["current"]["limit"] for m in report["motors"].values())
    assert report["feasible"] and exact <= 1.0
    assert exact <= verified * 1.01, (exact, verified)


def test_free_linkage_lengths_meet_their_conditions_and_export(seed):
    """With the linkage lengths free (N = 8, both cranks oscillating): within their bounds, the rod condition
    L > sqrt(2) b met, no more electrical power than with the drive's own lengths (a feasible design of
    the free problem), verified along the re-simulated motion (closure, lever reach, singularity and motor
    limits), and exported feasible for a mechanism built to the chosen lengths, which the sidecar names."""
    from robur_opt.ocp.mechanism_settings import DEFAULT_LINKAGE_BOUNDS
    from robur_opt.setpoints import motor_setpoints

    transcription = Collocation(8, 3, "radau")   # N = 6 re-simulates 3-6 % off periodic, fixed lengths or free
    free = dataclasses.replace(OSCILLATING, linkage_bounds=DEFAULT_LINKAGE_BOUNDS)
    solution, record = solve_ocp(PeriodicFlightOCP.of(MechanismDrive(MODEL, SETTINGS, seed, free), transcription))
    assert record["converged"] and record["verification"]["passed"], record["verification"]
    assert record["mechanism_in_the_loop"]["linkage_lengths_free"] is True
    _, fixed_record = solve_ocp(PeriodicFlightOCP.of(MechanismDrive(MODEL, SETTINGS, seed, OSCILLATING), transcription),
                                verify_solution=False)
    assert record["mean_power_W"] <= fixed_record["mean_power_W"] * (1 + 2e-3), \
        (record["mean_power_W"], fixed_record["mean_power_W"])
    for name in ("front", "rear"):
        chosen, bounds = record["drive"][name], DEFAULT_LINKAGE_BOUNDS[name]
        for key, (low, high) in bounds.items():
            assert low * (1 - 1e-6) <= chosen[key] <= high * (1 + 1e-6), (name, key, chosen[key])
        assert chosen["L_m"] > np.sqrt(2.0) * chosen["b_m"]
    limits = record["verification"]["motor_limits"]
    assert limits["min_motor_jacobian"] >= 0.05 * 0.99 and limits["max_lever_sine"] <= 0.98 + 1e-3
    setpoints = motor_setpoints(record, solution.dense, 400.0, source="free-linkage solve")
    assert setpoints.feasible
    assert {name: setpoints.sidecar[name] for name in ("front", "rear")} == \
        {name: {k: record["drive"][name][k] for k in ("a_m", "b_m", "L_m")} for name in ("front", "rear")}
