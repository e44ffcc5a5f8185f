"""Equations of motion of the body with kinematically driven wings, and the joint torques (CasADi).

Generalised coordinates ``Q = (x, z, pitch, dihedral, shoulder_incidence, wrist_sweep, wrist_incidence)``:
the body's position in the vertical plane (world x forward, z up) and pitch (nose up), and the four joint
angles shared by both wings (symmetric wingbeat).  From the kinetic energy ``T(Q, Qdot)`` of the rigid body
(fuselage + tail) and the four wing panels, and the potential ``V(Q)``, Lagrange's equations give::

    M(Q) Qddot + h(Q, Qdot) + dV/dQ = Q_aero(Q, Qdot) + (0, 0, 0, tau_both_wings)
    M = d^2 T / dQdot^2,   h = d/dQ(dT/dQdot) Qdot - dT/dQ,   Q_aero = sum_i J_i(Q)^T F_i

assembled by Kane's method from automatically differentiated Jacobians, so the inertial coupling between flapping wings and body is exact.  The
joints are driven: given their accelerations, the first three rows give the body accelerations and the last
four the torques.  Each strip's centre of pressure is placed from the angle of attack seen at the quarter
chord; the force is then computed from the air velocity *at that same material point* and applied there
(``J_i`` is its Jacobian).  Lift is thus perpendicular to the velocity of its point of application and does
no work: the aerodynamic forces only dissipate energy (tested), so no optimiser can draw power from a
modelling artefact.  The -y wing mirrors the +y wing, so its energy and generalised forces equal the +y wing's
and are counted by a factor 2; torques are reported for one wing.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.runtime import compile_beside, direct_call
from robur_opt.models.aero_models import AERODYNAMIC_MODELS, QuasiSteadyStrips
from robur_opt.models.airfoil import AirfoilModel, flat_plate, s4083
from robur_opt.models.parameters import VEHICLE_PARAMETERS, NamedParameters
from robur_opt.models.strip_aero import StripAir, centre_of_pressure, strip_force
from robur_opt.models.wing_aero import wing_aero
from robur_opt.models.vehicle import WingGeometry, load_vehicle_config, tail_area, tail_mass, total_mass, wing_mass
from robur_opt.models.wing import body_rotation, panel_inertia, rot_y, strip_stations, to_world, wing_panels

N_BODY = 3
N_JOINTS = 4
N_COORDINATES = N_BODY + N_JOINTS
PARAMETERS_REQUIRED = {"default_in": [0.0] * 4 + [math.nan] * 2}
"""A Function called by name without its ``parameters`` (or, where the aerodynamic model has states, its
``aero_state``) gives NaN (CasADi would take zeros: no mass, no air), so that a forgotten input fails
loudly."""


def tail_airfoil(config: dict[str, Any]) -> AirfoilModel:
    """The tail's flat-plate section from the config."""
    tail = config["tail"]
    return flat_plate(
        lift_slope=tail["lift_slope_per_rad"], max_lift=tail["max_lift"], stall_angle=tail["stall_angle_rad"],
        stall_width=tail["stall_width_rad"], cd0=tail["profile_drag_cd0"], cd2=tail["profile_drag_cd2"],
        name="tail flat plate",
    )


def strip_air(config: dict[str, Any]) -> StripAir:
    """Air properties and regularisation from the config."""
    return StripAir(
        density=config["environment"]["air_density_kg_m3"],
        kinematic_viscosity=config["environment"]["kinematic_viscosity_m2_s"],
        speed_regularisation=config["aerodynamics"]["speed_regularisation_m_s"],
        angle_regularisation=config["aerodynamics"]["angle_regularisation_m_s"],
        oswald_efficiency=config["wing"]["oswald_efficiency"],
    )


def panel_inertial_terms(mass: Any, inertia: Any, centroid: Any, rotation: Any, q: Any, qd: Any,
                         gravity: Any) -> tuple[Any, Any, Any]:
    """One panel's share (both wings': twice the +y panel's) of Kane's mass matrix and of the bias, its
    velocity terms and its gravity terms apart (see :meth:`FlightModel.inertial_terms`)."""
    jac_v = ca.jacobian(centroid, q)
    velocity = ca.mtimes(jac_v, qd)
    omega = _angular_velocity(rotation, q, qd)
    jac_w = ca.jacobian(omega, qd)
    conv_v = ca.mtimes(ca.jacobian(velocity, q), qd)
    conv_w = ca.mtimes(ca.jacobian(omega, q), qd)
    mass_matrix = 2.0 * (mass * ca.mtimes(jac_v.T, jac_v) + ca.mtimes(jac_w.T, ca.mtimes(inertia, jac_w)))
    gyroscopic = ca.mtimes(inertia, conv_w) + ca.cross(omega, ca.mtimes(inertia, omega))
    velocity_terms = 2.0 * (mass * ca.mtimes(jac_v.T, conv_v) + ca.mtimes(jac_w.T, gyroscopic))
    return mass_matrix, velocity_terms, 2.0 * mass * gravity * jac_v[2, :].T


def _angular_velocity(rotation_world: Any, coordinates: Any, rates: Any) -> Any:
    """Body-axes angular velocity of a frame whose world rotation depends on the coordinates."""
    rotation_rate = ca.reshape(ca.mtimes(ca.jacobian(ca.vec(rotation_world), coordinates), rates), 3, 3)
    skew = ca.mtimes(rotation_world.T, rotation_rate)
    return ca.vertcat(skew[2, 1], skew[0, 2], skew[1, 0])


@dataclass(frozen=True)
class Physics:
    """What the expressions are written on: the config (numbers, or the named parameters' symbols), the air,
    the tail's section and gravity taken from it."""

    config: dict[str, Any]
    air: StripAir
    tail_airfoil: AirfoilModel
    gravity: Any

    @classmethod
    def of(cls, config: dict[str, Any]) -> Physics:
        return cls(config, strip_air(config), tail_airfoil(config), config["environment"]["gravity_m_s2"])


@dataclass(frozen=True)
class AeroTerms:
    """Generalised aerodynamic forces of the parts of the vehicle and the world force on each side."""

    wing: Any           # one wing's generalised force (7x1)
    tail: Any           # (7x1)
    fuselage: Any       # (7x1)
    wing_force_world: Any   # one wing's resultant aerodynamic force in world axes (3x1)
    wing_moment_world: Any  # one wing's moment about the body origin in world axes (3x1)
    state_rate: Any = None  # the aerodynamic model's state rates (one wing's strips, in order)
    equilibrium: Any = None  # and where its states rest in the flow of this instant


class FlightModel:
    """The flight model: every expression written once, compiled into CasADi Functions.

    ``dynamics(Q, Qdot, joint_acceleration, morphology, parameters) -> (body_acceleration, joint_torque,
    aero_joint_torque, aero_generalised_force, energy)`` (torques of one wing) with ``morphology =
    (wing_area_m2, aspect_ratio)``; ``body_acceleration`` = (xddot, zddot, pitchddot) of the free body.

    ``inverse_dynamics(Q, Qdot, Qddot, morphology, parameters) -> (body_reaction, joint_torque,
    aero_joint_torque, aero_generalised_force)`` for a prescribed motion of every coordinate;
    ``body_reaction`` is what must act on the body besides gravity and air (zero in free flight; the sting
    force and moment of a wind tunnel).

    ``parameters``: the vehicle's constants (:attr:`parameters`, named in
    :data:`robur_opt.models.parameters.VEHICLE_PARAMETERS`; their values from the config:
    :attr:`parameter_values`), inputs of every Function, so that one Function serves every vehicle.  Call
    the Functions by name (``model.dynamics(Q=..., ..., parameters=model.parameter_values)``).
    """

    def __init__(self, config: dict[str, Any] | None = None, aerodynamics: QuasiSteadyStrips | None = None,
                 airfoil: AirfoilModel | None = None) -> None:
        self.config = load_vehicle_config() if config is None else config
        self.airfoil = airfoil or s4083()   # another section: for comparisons (an inviscid thin plate)
        self.aerodynamics = aerodynamics or AERODYNAMIC_MODELS[self.config["aerodynamics"].get("model",
                                                                                              "quasi_steady_strips")]()
        constants = {section: dict(values) if isinstance(values, dict) else values
                     for section, values in self.config.items()}
        for section, values in self.aerodynamics.parameter_config().items():
            constants[section] = {**constants.get(section, {}), **values}
        self.parameters = NamedParameters(VEHICLE_PARAMETERS + self.aerodynamics.parameters, constants)
        self.parameter_values = self.parameters.values
        strips = 2 * self.config["wing"]["strips_per_panel"]
        self.aero_state_names = tuple(f"{panel}_strip_{k}_state_{j}" for panel in ("inner", "outer")
                                      for k in range(strips // 2) for j in range(self.aerodynamics.states_per_strip()))
        self.n_aero_states = len(self.aero_state_names)
        self._numeric = Physics.of(constants)
        self._symbolic = Physics.of(self.parameters.symbolic_config(constants))
        self.tail_airfoil, self.air, self.gravity = self._numeric.tail_airfoil, self._numeric.air, self._numeric.gravity
        self._build()

    # -- parts -----------------------------------------------------------------------------------
    def _wing_aero(self, q: Any, qd: Any, geometry: WingGeometry, side: int, physics: Physics,
                   aero_state: Any) -> tuple[Any, ...]:
        return wing_aero(self, q, qd, geometry, side, physics, aero_state, N_BODY)

    def _tail_aero(self, q: Any, qd: Any, wing_area: Any, physics: Physics) -> Any:
        tail, air, airfoil = physics.config["tail"], physics.air, physics.tail_airfoil
        area = tail_area(physics.config, wing_area)
        span = (tail["aspect_ratio"] * area) ** 0.5
        chord = area / span
        rotation = ca.mtimes(body_rotation(q[2]), rot_y(-tail["incidence_rad"]))
        chord_world, normal_world = rotation[:, 0], rotation[:, 2]
        generalised = ca.SX.zeros(N_COORDINATES)
        for eta, width in strip_stations(span, tail["strips"]):
            y = eta - span / 2.0
            quarter_chord = to_world(q, ca.vertcat(-tail["lever_arm_m"], y, 0.0))
            jac_qc = ca.jacobian(quarter_chord, q)
            jac_chord = ca.jacobian(chord_world, q)
            xi = centre_of_pressure(-ca.mtimes(jac_qc, qd), chord_world, normal_world, airfoil, air)
            jac_cp = jac_qc + (0.25 - xi) * chord * jac_chord
            strip = strip_force(-ca.mtimes(jac_cp, qd), chord_world, normal_world, chord, width, tail["aspect_ratio"],
                                airfoil, air)
            generalised += ca.mtimes(jac_cp.T, strip.force)
        return generalised

    def _fuselage_drag(self, qd: Any, physics: Physics) -> Any:
        body, air = physics.config["body"], physics.air
        velocity = ca.vertcat(qd[0], qd[1])
        speed = ca.sqrt(ca.sumsqr(velocity) + air.speed_regularisation**2)
        force = -0.5 * air.density * body["drag_coefficient"] * body["frontal_area_m2"] * speed * velocity
        return ca.vertcat(force, ca.SX.zeros(N_COORDINATES - 2))

    def _rigid_bodies(self, q: Any, geometry: WingGeometry, wing_area: Any,
                      physics: Physics) -> list[tuple[Any, Any, Any, Any]]:
        """``(mass, inertia, centre-of-mass world position, world rotation)`` of the +y wing's panels."""
        wing_cfg = physics.config["wing"]
        panel_mass = wing_mass(physics.config, wing_area) / 2.0
        bodies = []
        for panel in wing_panels(q[N_BODY:], geometry, wing_cfg["shoulder_position_m"],
                                 wing_cfg["twist_axis_chord_fraction"], 1):
            centroid = to_world(q, panel.point(panel.span / 2.0, 0.5))
            rotation = ca.mtimes(body_rotation(q[2]), panel.rotation)
            bodies.append((panel_mass, panel_inertia(panel_mass, panel.span, panel.chord), centroid, rotation))
        return bodies

    def _rigid_body_constants(self, wing_area: Any, physics: Physics) -> tuple[Any, Any]:
        config = physics.config
        mass = config["body"]["mass_kg"] + tail_mass(config, wing_area)
        inertia = config["body"]["pitch_inertia_kg_m2"] + tail_mass(config, wing_area) * config["tail"]["lever_arm_m"] ** 2
        return mass, inertia

    def energies(self, q: Any, qd: Any, morphology: Any, physics: Physics | None = None) -> tuple[Any, Any]:
        """Kinetic and potential energy [J] of the whole vehicle (both wings); ``physics``: the constants the
        expressions take (None: the config's numbers)."""
        physics = physics or self._numeric
        geometry = WingGeometry(morphology[0], morphology[1])
        rigid_mass, rigid_inertia = self._rigid_body_constants(morphology[0], physics)
        kinetic = 0.5 * rigid_mass * (qd[0] ** 2 + qd[1] ** 2) + 0.5 * rigid_inertia * qd[2] ** 2
        potential = rigid_mass * physics.gravity * q[1]
        for mass, inertia, centroid, rotation in self._rigid_bodies(q, geometry, morphology[0], physics):
            velocity = ca.mtimes(ca.jacobian(centroid, q), qd)
            omega = _angular_velocity(rotation, q, qd)
            kinetic += 2.0 * (0.5 * mass * ca.sumsqr(velocity) + 0.5 * ca.bilin(inertia, omega, omega))
            potential += 2.0 * mass * physics.gravity * centroid[2]
        return kinetic, potential

    def inertial_terms(self, q: Any, qd: Any, morphology: Any, physics: Physics | None = None) -> tuple[Any, Any]:
        """Mass matrix ``M`` and bias ``h + dV/dQ`` by Kane's method (both wings).

        For each panel with centre-of-mass Jacobian ``J_v`` and body-axes angular-velocity Jacobian ``J_w``:
        ``M += m J_v^T J_v + J_w^T I J_w`` and ``h += m J_v^T (dJ_v/dt Qdot) + J_w^T (I dJ_w/dt Qdot + w x I w)``,
        gravity ``+ m g J_v[z]^T``.  Equal to the Lagrangian ``d^2T/dQdot^2`` and
        ``d/dQ(dT/dQdot) Qdot - dT/dQ + dV/dQ`` (checked in the tests), at a fraction of the operations.
        """
        physics = physics or self._numeric
        geometry = WingGeometry(morphology[0], morphology[1])
        rigid_mass, rigid_inertia = self._rigid_body_constants(morphology[0], physics)
        mass_matrix = ca.SX.zeros(N_COORDINATES, N_COORDINATES)
        mass_matrix[0, 0] = rigid_mass
        mass_matrix[1, 1] = rigid_mass
        mass_matrix[2, 2] = rigid_inertia
        bias = ca.SX.zeros(N_COORDINATES)
        bias[1] = rigid_mass * physics.gravity
        for body in self._rigid_bodies(q, geometry, morphology[0], physics):
            panel_mass_matrix, velocity_terms, gravity_terms = panel_inertial_terms(*body, q, qd, physics.gravity)
            mass_matrix += panel_mass_matrix
            bias += velocity_terms
            bias += gravity_terms
        return mass_matrix, bias

    def aero_terms(self, q: Any, qd: Any, morphology: Any, side: int = 1, physics: Physics | None = None,
                   aero_state: Any = None) -> AeroTerms:
        """Generalised aerodynamic forces (symbolic) for one wing on ``side``, the tail and the fuselage, with
        the aerodynamic model's states ``aero_state`` (none for the quasi-steady strips)."""
        physics = physics or self._numeric
        aero_state = ca.SX(0, 1) if aero_state is None else aero_state
        geometry = WingGeometry(morphology[0], morphology[1])
        wing, force, moment, rate, equilibrium = self._wing_aero(q, qd, geometry, side, physics, aero_state)
        return AeroTerms(wing, self._tail_aero(q, qd, morphology[0], physics), self._fuselage_drag(qd, physics),
                         force, moment, rate, equilibrium)

    # -- assembly --------------------------------------------------------------------------------
    def _build(self) -> None:
        q = ca.SX.sym("Q", N_COORDINATES)
        qd = ca.SX.sym("Qdot", N_COORDINATES)
        joint_acc = ca.SX.sym("joint_acceleration", N_JOINTS)
        morphology = ca.SX.sym("morphology", 2)
        physics, parameters = self._symbolic, self.parameters.symbols
        aero_state = ca.SX.sym("aero_state", self.n_aero_states)
        kinetic, potential = self.energies(q, qd, morphology, physics)
        mass_matrix, bias = self.inertial_terms(q, qd, morphology, physics)
        aero = self.aero_terms(q, qd, morphology, physics=physics, aero_state=aero_state)
        generalised = 2.0 * aero.wing + aero.tail + aero.fuselage
        b, j = slice(0, N_BODY), slice(N_BODY, N_COORDINATES)
        rhs = generalised[b] - bias[b] - ca.mtimes(mass_matrix[b, j], joint_acc)
        body_acc = ca.solve(mass_matrix[b, b], rhs)
        torque_both = ca.mtimes(mass_matrix[j, b], body_acc) + ca.mtimes(mass_matrix[j, j], joint_acc) + bias[j] - generalised[j]
        # Common-subexpression elimination merges the many copies of the joint rotations' sines and cosines.
        self.dynamics = ca.Function(
            "flight_dynamics",
            [q, qd, joint_acc, morphology, parameters, aero_state],
            ca.cse([body_acc, torque_both / 2.0, -aero.wing[j], generalised, kinetic + potential, aero.state_rate]),
            ["Q", "Qdot", "joint_acceleration", "morphology", "parameters", "aero_state"],
            ["body_acceleration", "joint_torque", "aero_joint_torque", "aero_generalised_force", "energy",
             "aero_state_rate"],
            PARAMETERS_REQUIRED,
        )
        self.mass_matrix = ca.Function("mass_matrix", [q, morphology, parameters], [mass_matrix],
                                       ["Q", "morphology", "parameters"], ["mass_matrix"],
                                       {"default_in": [0.0, 0.0, math.nan]})
        acceleration = ca.SX.sym("Qddot", N_COORDINATES)
        required = ca.mtimes(mass_matrix, acceleration) + bias - generalised
        self.inverse_dynamics = ca.Function(
            "flight_inverse_dynamics",
            [q, qd, acceleration, morphology, parameters, aero_state],
            ca.cse([required[b], required[j] / 2.0, -aero.wing[j], generalised, aero.state_rate]),
            ["Q", "Qdot", "Qddot", "morphology", "parameters", "aero_state"],
            ["body_reaction", "joint_torque", "aero_joint_torque", "aero_generalised_force", "aero_state_rate"],
            PARAMETERS_REQUIRED,
        )
        self.aero_equilibrium = ca.Function(
            "aero_equilibrium", [q, qd, morphology, parameters], [aero.equilibrium],
            ["Q", "Qdot", "morphology", "parameters"], ["aero_state"], {"default_in": [0.0] * 3 + [math.nan]})

    def body_reaction_and_torque(self, Q: Any, Qdot: Any, Qddot: Any, morphology: Any,
                                 parameters: Any, aero_state: Any = None) -> tuple[Any, Any, Any]:
        """:attr:`inverse_dynamics`' ``body_reaction``, ``joint_torque`` (one wing) and ``aero_state_rate`` for
        a prescribed motion (symbolic or numeric): what every OCP mode's point model constrains."""
        out = self.inverse_dynamics(Q=Q, Qdot=Qdot, Qddot=Qddot, morphology=morphology, parameters=parameters,
                                    aero_state=ca.SX(0, 1) if aero_state is None else aero_state)
        return out["body_reaction"], out["joint_torque"], out["aero_state_rate"]

    @functools.cached_property
    def body_acceleration(self) -> Callable[..., list[np.ndarray]]:
        """``(Q, Qdot, joint_acceleration, morphology, parameters) -> [body_acceleration]`` (numpy), the first output of
        :attr:`dynamics` alone, compiled and called directly (:func:`robur_opt.runtime.compiled_call.direct_call`): the
        right-hand side an adaptive integrator evaluates tens of thousands of times, one point at a time
        (the OCP's verification).  Not thread-safe."""
        return direct_call(self._body_acceleration_function)

    def compile_body_acceleration_beside(self) -> bool:
        """Start compiling :attr:`body_acceleration`'s library on a thread, unless it is cached
        (:func:`robur_opt.runtime.codegen.compile_beside`: 2 s of gcc on first use, which a solve spends inside IPOPT
        instead of before its verification).  Returns whether a thread was started."""
        return compile_beside(self._body_acceleration_function)

    @functools.cached_property
    def _body_acceleration_function(self) -> ca.Function:
        names = self.dynamics.name_in()
        inputs = dict(zip(names, self.dynamics.sx_in()))
        out = self.dynamics(**inputs)
        if not self.n_aero_states:   # the verification's right-hand side as it always was
            return ca.Function("flight_body_acceleration", list(inputs.values())[:-1], [out["body_acceleration"]],
                               names[:-1], ["body_acceleration"])
        return ca.Function("flight_body_acceleration", list(inputs.values()),
                           [out["body_acceleration"], out["aero_state_rate"]], names,
                           ["body_acceleration", "aero_state_rate"])

    def total_mass(self, wing_area: float) -> float:
        """Body + tail + both wings [kg]."""
        return float(total_mass(self.config, wing_area))

    def weight_N(self, wing_area: float) -> float:
        """The vehicle's weight [N] with wings of ``wing_area`` [m^2]."""
        return self.total_mass(wing_area) * self.gravity


def body_reaction_scale(weight_N: float) -> np.ndarray:
    """Nominal magnitudes of a body reaction ``(X force, Z force, pitching moment)`` [N, N, N m]: the weight
    for the forces, the weight times 0.2 m (about the half-span) for the moment.  The scale of the OCP's body
    equations and cycle means, and of the verification's cycle-mean residual."""
    return np.array([weight_N, weight_N, 0.2 * weight_N])


@functools.lru_cache(maxsize=4)
def default_flight_model() -> FlightModel:
    """The flight model on the embedded default config (built once per process)."""
    return FlightModel()

