"""The model's constants as named parameters: every one is in the config, the Functions take them as an
input (one Function, hence one compiled library, for every vehicle), the values they give equal the
expressions with the numbers written in, and the derivative with respect to any of them is CasADi's."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from robur_opt.models.dynamics import FlightModel, default_flight_model
from robur_opt.models.parameters import VEHICLE_PARAMETERS, NamedParameters
from robur_opt.models.vehicle import load_vehicle_config
from robur_opt.ocp.collocation import Collocation
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP
from robur_opt.ocp.seed import default_seed

OTHER = {"body.mass_kg": 0.62, "environment.air_density_kg_m3": 1.1, "tail.lever_arm_m": 0.3,
         "tail.lift_slope_per_rad": 4.9, "wing.oswald_efficiency": 0.8, "body.drag_coefficient": 0.3}


def _other_vehicle() -> FlightModel:
    config = load_vehicle_config(overrides=OTHER)
    config["wing"]["shoulder_position_m"] = [0.01, 0.04, -0.005]
    return FlightModel(config)


DEFAULT = default_flight_model()
OTHER_MODEL = _other_vehicle()


def _state(seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    q = np.concatenate([[0.1, 0.2, 0.05], rng.uniform(-0.6, 0.6, 4)])
    qd = np.concatenate([[10.0, 0.3, 0.1], rng.uniform(-8.0, 8.0, 4)])
    return q, qd, rng.uniform(-300.0, 300.0, 4), rng.uniform(-5.0, 5.0, 7), np.array([0.22, 7.5])


def test_every_parameter_is_a_number_of_the_config_with_a_unit() -> None:
    config = load_vehicle_config()
    named = NamedParameters(VEHICLE_PARAMETERS, config)
    assert len(set(named.names)) == named.size == len(VEHICLE_PARAMETERS)
    assert named.value("body.mass_kg") == config["body"]["mass_kg"]
    assert named.value("wing.shoulder_position_m[1]") == config["wing"]["shoulder_position_m"][1]
    assert all(row["unit"] for row in named.table())
    np.testing.assert_array_equal(DEFAULT.parameter_values, named.values)


def test_one_function_serves_every_vehicle() -> None:
    """Two vehicles' Functions are the same Function: the same serialisation (so the same cache key and
    library), only the parameters' values differ."""
    for name in ("dynamics", "inverse_dynamics", "mass_matrix"):
        assert getattr(DEFAULT, name).serialize() == getattr(OTHER_MODEL, name).serialize(), name
    assert not np.array_equal(DEFAULT.parameter_values, OTHER_MODEL.parameter_values)


def test_the_parameters_input_gives_the_expressions_with_the_numbers_written_in() -> None:
    """The default model's Function fed the other vehicle's parameters equals the other vehicle's own
    expressions built on its config's numbers (no symbol): every parameter reaches its place."""
    q_s, qd_s, qdd_s = ca.SX.sym("q", 7), ca.SX.sym("qd", 7), ca.SX.sym("qdd", 7)
    m_s = ca.SX.sym("m", 2)
    mass_matrix, bias = OTHER_MODEL.inertial_terms(q_s, qd_s, m_s)
    aero = OTHER_MODEL.aero_terms(q_s, qd_s, m_s)
    kinetic, potential = OTHER_MODEL.energies(q_s, qd_s, m_s)
    generalised = 2.0 * aero.wing + aero.tail + aero.fuselage
    numbers = ca.Function("numbers", [q_s, qd_s, qdd_s, m_s],
                          [ca.mtimes(mass_matrix, qdd_s) + bias - generalised, kinetic + potential])
    for seed in range(5):
        q, qd, _, qdd, morphology = _state(seed)
        required, energy = (np.asarray(v).ravel() for v in numbers(q, qd, qdd, morphology))
        out = DEFAULT.inverse_dynamics(Q=q, Qdot=qd, Qddot=qdd, morphology=morphology,
                                       parameters=OTHER_MODEL.parameter_values)
        np.testing.assert_allclose(np.asarray(out["body_reaction"]).ravel(), required[:3], rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(np.asarray(out["joint_torque"]).ravel(), required[3:] / 2.0, rtol=1e-11,
                                   atol=1e-11)
        total = DEFAULT.dynamics(Q=q, Qdot=qd, joint_acceleration=qdd[3:], morphology=morphology,
                                 parameters=OTHER_MODEL.parameter_values)["energy"]
        assert float(total) == pytest.approx(float(energy[0]), rel=1e-12)


@pytest.mark.parametrize("name", ["body.mass_kg", "environment.air_density_kg_m3", "tail.lever_arm_m",
                                  "wing.shoulder_position_m[0]", "tail.profile_drag_cd0"])
def test_the_derivative_with_respect_to_a_parameter_is_casadis(name: str) -> None:
    """d(body acceleration)/d(parameter) by CasADi's automatic derivative against a central difference."""
    parameters = ca.SX.sym("p", DEFAULT.parameters.size)
    q, qd, qdd_joint, _, morphology = _state(7)
    acceleration = DEFAULT.dynamics(Q=q, Qdot=qd, joint_acceleration=qdd_joint, morphology=morphology,
                                    parameters=parameters)["body_acceleration"]
    k = DEFAULT.parameters.names.index(name)
    derivative = ca.Function("d", [parameters], [ca.jacobian(acceleration, parameters)[:, k]])
    values = DEFAULT.parameter_values
    automatic = np.asarray(derivative(values)).ravel()
    step = 1e-6 * max(abs(values[k]), 1e-2)
    plus, minus = values.copy(), values.copy()
    plus[k] += step
    minus[k] -= step
    accelerate = ca.Function("a", [parameters], [acceleration])
    central = (np.asarray(accelerate(plus)).ravel() - np.asarray(accelerate(minus)).ravel()) / (2.0 * step)
    assert np.any(np.abs(automatic) > 1e-6), f"{name} does not reach the body's acceleration"
    np.testing.assert_allclose(automatic, central, rtol=1e-5, atol=1e-7 * np.max(np.abs(automatic)))


@pytest.mark.parametrize("mode", [{}, {"wind_tunnel": True}, {"sinusoidal_joints": True}])
def test_one_interval_library_serves_every_vehicle(mode: dict) -> None:
    """The OCP's interval Function (what its compiled library is keyed and generated from) is the same for
    two vehicles: the constants travel in its scales input."""
    serialised = []
    for model in (DEFAULT, OTHER_MODEL):
        seed = default_seed(DEFAULT, 10.0)
        ocp = PeriodicFlightOCP(model, FlightOCPSettings(10.0, **mode), Collocation(3, 3), seed)
        problem, _ = ocp.build()
        block = problem.local_blocks[0]
        serialised.append((block.function.serialize(), block.scales))
    assert serialised[0][0] == serialised[1][0]
    assert not np.array_equal(serialised[0][1], serialised[1][1])


def test_the_shoulders_lateral_offset_leaves_the_longitudinal_motion_alone() -> None:
    """A symmetric pair of wings moved sideways together (``wing.shoulder_position_m[1]``) changes no force
    or moment in the plane of symmetry: its derivative is exactly zero, where the fore-and-aft offset's is
    not."""
    parameters = ca.SX.sym("p", DEFAULT.parameters.size)
    q, qd, qdd_joint, _, morphology = _state(3)
    out = DEFAULT.dynamics(Q=q, Qdot=qd, joint_acceleration=qdd_joint, morphology=morphology, parameters=parameters)
    names = DEFAULT.parameters.names
    sensitivity = ca.Function("s", [parameters], [ca.jacobian(ca.vertcat(out["body_acceleration"], out["joint_torque"]),
                                                              parameters)])
    jacobian = np.asarray(sensitivity(DEFAULT.parameter_values))
    assert np.all(jacobian[:, names.index("wing.shoulder_position_m[1]")] == 0.0)
    assert np.any(np.abs(jacobian[:, names.index("wing.shoulder_position_m[0]")]) > 1e-3)


def test_one_mechanism_library_serves_every_motor_and_linkage() -> None:
    """The mechanism-in-the-loop point Functions (what its interval library is generated from) are the same
    for another motor and other linkage lengths: their constants are values of the ``K`` input."""
    import dataclasses

    from robur_opt.models.linkage import ParallelLinkage
    from robur_opt.models.wing_drive import WingDrive
    from robur_opt.ocp.mechanism_settings import MechanismSettings
    from robur_opt.ocp.modes.mechanism import MechanismDrive

    seed = default_seed(DEFAULT, 10.0)
    default = MechanismSettings(front_crank="oscillating", rear_crank="oscillating")
    other = dataclasses.replace(default, motor=dataclasses.replace(default.motor, torque_constant_N_m_per_A=0.02,
                                                                   winding_resistance_ohm=0.4),
                                drive=WingDrive(ParallelLinkage(0.022, 0.017, 0.05), ParallelLinkage(0.021, 0.018, 0.047),
                                                1.2))
    models = []
    for settings in (default, other):
        mode = MechanismDrive(DEFAULT, FlightOCPSettings(10.0), seed, settings)
        models.append(mode.point_model(PeriodicFlightOCP.of(mode, Collocation(3, 3)).parameters()))
    assert models[0].function.serialize() == models[1].function.serialize()
    assert models[0].check.serialize() == models[1].check.serialize()
    difference = models[0].constants != models[1].constants
    names = DEFAULT.parameters.names + MechanismDrive(DEFAULT, FlightOCPSettings(10.0), seed, default).drive_parameters.names
    assert {name for name, differs in zip(names, difference) if differs} == {
        "motor.torque_constant_N_m_per_A", "motor.winding_resistance_ohm", "front.a_m", "front.b_m", "front.L_m",
        "rear.a_m", "rear.L_m", "bevel.ratio"}
