"""Mechanism in the loop: the periodic wingbeat with dihedral and shoulder incidence made by the linkage.

The free-joint problem (:mod:`robur_opt.ocp.modes.free_joints`) with the two driven joints replaced by the
mechanisms' crank inputs (:mod:`robur_opt.models.drive_model`).  States: body ``(x, z, pitch)``, drive
coordinates ``(alpha_f, phi_f, alpha_r, phi_r)``, the wrist joints ``(sweep, incidence)``, and their rates.
Controls: the six drive and wrist accelerations, piecewise constant per interval.  Point variables also hold
the power splits: of the wrist joints' mechanical power (as in the free-joint problem), of each motor's
output power ``o+ - o- = tau_u udot`` and of its electrical power ``e+ - e- = P_elec``.

Each crank revolves or oscillates (a setting: :func:`robur_opt.ocp.mechanism_run.solve_mechanism_wingbeat`
solves the combinations and keeps the best verified one).  The gear ratios (and, with ``linkage_bounds``,
the linkage lengths) are design variables; the motors' current, rotor speed and electrical power, the
distance to the parallel singularity and the joint ranges are path constraints, checked between the
collocation points too.  Objective: the four motors' mean electrical power without regeneration plus the
wrist joints' mechanical power.  The motor's and the mechanism's constants are named parameters
(:mod:`robur_opt.models.drive_parameters`) after the flight model's in the point Functions' ``K``.
Derivation and measurements: docs/ocp.md.  Verification re-simulates the body with the joint motion the
mechanism makes and checks the motor and linkage limits with the export's own check.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import casadi as ca
import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.models.drive_model import drive_kinematics, motor_loads
from robur_opt.models.drive_parameters import DriveConstants, drive_parameters
from robur_opt.models.dynamics import N_BODY, FlightModel
from robur_opt.ocp.collocation import PointModel
from robur_opt.ocp.flight_settings import FlightOCPSettings, Seed
from robur_opt.ocp.layout import Layout
from robur_opt.ocp.linkage_design import constrain_rod_condition, linkage_guess, linkage_variable
from robur_opt.ocp.mechanism_settings import MechanismSettings
from robur_opt.ocp.modes.base import (
    POWER_SCALE_W,
    FlightMode,
    GlobalVariable,
    Rows,
    assemble_info,
    point_model_of,
    stack_rows,
)
from robur_opt.ocp.modes.crank_guess import fit_crank_guess
from robur_opt.ocp.modes.registry import register_mode
from robur_opt.ocp.objectives import PEAK_CURRENT
from robur_opt.ocp.modes.mechanism_answer import (  # noqa: F401 (the mode's names, also imported from here)
    GEAR_RATIOS,
    LINKAGE,
    N_DRIVE,
    N_WRIST,
    WRIST_JOINTS,
    MechanismAnswer,
)
from robur_opt.ocp.structured_nlp import TranscribedProblem


ReferenceMotion = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""``s -> (Q, Qdot, Qddot)`` (n x 7 each, the flight model's coordinates) at normalised times: what to start
from (a free-joint solution's :meth:`OCPSolution.coordinates`, or the seed sinusoid in straight flight)."""


@register_mode("mechanism", "free flight, dihedral and shoulder incidence made by the linkage and the motors")
class MechanismDrive(MechanismAnswer, FlightMode):
    """Free flight with the linkage and motors in the loop (see the module docstring)."""

    objective_quantities = ("current", "output_power")
    mumps_compressed_ordering = False   # METIS: the compressed ordering took other paths (docs/measurements.md)

    objective_description = ("mean of the four motors' electrical power without regeneration (sum e+, "
                             "e+ - e- = R i^2 + rotor power) plus 2 sum |tau qdot| of the wrist joints; "
                             "plus rho mean(sum qddot^2) reported as regularisation_W")
    compiles_on_first_use = False   # minutes of gcc: its lane programs unless cached (solve --mechanism compiles)
    joints_are_states = False
    states = Layout([("body", N_BODY), ("drive", N_DRIVE), ("wrist", N_WRIST), ("body_rates", N_BODY),
                     ("drive_rates", N_DRIVE), ("wrist_rates", N_WRIST)])
    points = Layout([("body_acc", N_BODY), ("drive_acc", N_DRIVE), ("wrist_acc", N_WRIST),
                     ("wrist_plus", N_WRIST), ("wrist_minus", N_WRIST),            # the wrist joints' power split
                     ("output_plus", N_DRIVE), ("output_minus", N_DRIVE),          # each motor's output power
                     ("electrical_plus", N_DRIVE), ("electrical_minus", N_DRIVE)])  # and its electrical power
    ACCELERATIONS = ("body_acc", "drive_acc", "wrist_acc")

    def __init__(self, model: FlightModel, settings: FlightOCPSettings, seed: Seed,
                 mechanism: MechanismSettings | None = None, reference: ReferenceMotion | None = None,
                 gear_ratio_guess: np.ndarray | None = None) -> None:
        """``reference``: the motion to start from (the seed's sinusoid when None); ``gear_ratio_guess``: the
        (front, rear) gear ratios to start from (the motor's own when None), clipped to their bounds."""
        if settings.wind_tunnel or settings.sinusoidal_joints:
            raise UserInputError("the mechanism-in-the-loop problem is a free-flight problem with general joints: "
                                 "wind_tunnel and sinusoidal_joints must be off")
        super().__init__(model, settings, seed)
        self.mechanism = mechanism or MechanismSettings()
        self.drive, self.motor = self.mechanism.drive, self.mechanism.motor
        self.reference = reference or self.seed_coordinates
        self._gear_ratio_start = self.motor.gear_ratio if gear_ratio_guess is None else \
            np.asarray(gear_ratio_guess, float)
        self._crank_guess = fit_crank_guess(self.drive, (self.mechanism.front_crank, self.mechanism.rear_crank),
                                            self.reference, 1.0 / self.seed.genes[2])
        self.free_linkage = self.mechanism.free_linkage
        self.drive_parameters = drive_parameters(self.drive, self.motor)
        c, cd, cdd = (ca.SX.sym(n, N_DRIVE) for n in ("c", "cd", "cdd"))
        tau, gear, lengths = ca.SX.sym("tau", 2), ca.SX.sym("gear_ratios", 2), ca.SX.sym("lengths", 6)
        drive_k = ca.SX.sym("drive_parameters", self.drive_parameters.size)
        k = DriveConstants.of(drive_k)
        kin = drive_kinematics(self.drive, c, cd, cdd, lengths, k.bevel_ratio)
        loads = self._complementary_loads(kin, tau, gear, k)
        self._motion = ca.Function("drive_motion", [c, cd, cdd, tau, gear, lengths, drive_k],
                                   [kin["q"], kin["qd"], kin["qdd"], kin["u"], kin["ud"], kin["udd"], loads["tau_u"],
                                    loads["current"], loads["electrical_power"], kin["motor_jacobian"], kin["lever"]],
                                   ["c", "cd", "cdd", "tau", "gear_ratios", "linkage_lengths", "drive_parameters"],
                                   ["q", "qd", "qdd", "u", "ud", "udd", "tau_u", "current", "electrical_power",
                                    "motor_jacobian", "lever"], {"default_in": [0.0] * 6 + [math.nan]})
        # the joints alone, the same expressions: what a re-simulation asks for at every right-hand side
        self._joint_motion = ca.Function("drive_joint_motion", [c, cd, cdd, lengths, drive_k],
                                         [kin["q"], kin["qd"], kin["qdd"]],
                                         ["c", "cd", "cdd", "linkage_lengths", "drive_parameters"], ["q", "qd", "qdd"],
                                         {"default_in": [0.0] * 4 + [math.nan]})

    @property
    def constants(self) -> np.ndarray:
        """The flight model's named parameters, then the motor's and the mechanism's (``DRIVE_PARAMETERS``)."""
        return np.concatenate([self.model.parameter_values, self.drive_parameters.values])

    def _split_constants(self, K: Any) -> tuple[Any, DriveConstants]:
        """A ``K`` symbol as the flight model's parameters and the drive's constants."""
        n = self.model.parameters.size
        return K[:n], DriveConstants.of(K[n:])

    # -- sizes, bounds, scales -------------------------------------------------------------------
    def state_info(self) -> dict[str, np.ndarray]:
        rate = self.config["ocp"]["joint_rate_limit_rad_s"]
        # with free lengths the closure, lever and singularity rows bound the half-phase instead
        phi_max = [math.pi / 2, math.pi / 2] if self.free_linkage else \
            [self.drive.front.max_half_phase(), self.drive.rear.max_half_phase()]
        wrist = self.joint_ranges[2:]
        blocks = self.body_state_info() | {
            "drive": {"lower": [-np.inf, -phi_max[0], -np.inf, -phi_max[1]],
                      "upper": [np.inf, phi_max[0], np.inf, phi_max[1]], "scale": 1.0},
            "wrist": {"lower": wrist[:, 0], "upper": wrist[:, 1], "scale": 1.0},
            "drive_rates": {"lower": -rate, "upper": rate, "scale": self.omega},
            "wrist_rates": {"lower": -rate, "upper": rate, "scale": self.omega}}
        return assemble_info(self.states, blocks | self.aero_state_info())

    def point_info(self) -> dict[str, np.ndarray]:
        omega, U = self.omega, self.points
        splits = ("wrist_plus", "wrist_minus", "output_plus", "output_minus", "electrical_plus", "electrical_minus")
        lower = U.assemble(body_acc=-np.inf, drive_acc=-np.inf, wrist_acc=-np.inf, **dict.fromkeys(splits, 0.0))
        upper = np.full(U.size, np.inf)
        upper[U["electrical_plus"]] = self.mechanism.limits().electrical_power_W
        if not self.settings.folding:
            lower[U.index("wrist_acc", 0)] = upper[U.index("wrist_acc", 0)] = 0.0   # the wrist sweep's
        scale = U.assemble(body_acc=[omega, omega, omega**2 * 0.1], drive_acc=omega**2, wrist_acc=omega**2,
                           **dict.fromkeys(splits, POWER_SCALE_W))
        return {"lower": lower, "upper": upper, "scale": scale}

    # -- the initial guess ---------------------------------------------------------------------------
    def state_guess(self, s: np.ndarray) -> np.ndarray:
        Q, Qd, _ = self.reference(s)
        c, cd, _ = self._crank_guess.motion(s)
        return self.states.assemble(body=Q[:, :N_BODY], drive=c, wrist=Q[:, WRIST_JOINTS], body_rates=Qd[:, :N_BODY],
                                    drive_rates=cd, wrist_rates=Qd[:, WRIST_JOINTS], **self.aero_state_guess(Q, Qd))

    def point_guess(self, s: np.ndarray) -> np.ndarray:
        Q, Qd, Qdd = self.reference(s)
        c, cd, cdd = self._crank_guess.motion(s)
        n = len(s)
        gear = self._gear_ratio_guess()
        lengths = linkage_guess(self.mechanism)
        values = self.drive_parameters.values
        motion = self._motion.map(n)(c=c.T, cd=cd.T, cdd=cdd.T, tau=np.zeros((2, n)), gear_ratios=gear,
                                     linkage_lengths=lengths, drive_parameters=values)
        q, qd, qdd = (np.asarray(motion[name]).T for name in ("q", "qd", "qdd"))
        Qf, Qdf, Qddf = (np.hstack([R[:, :N_BODY], r, R[:, WRIST_JOINTS]]) for R, r in ((Q, q), (Qd, qd), (Qdd, qdd)))
        tau = np.asarray(self.model.inverse_dynamics.map(n)(Q=Qf.T, Qdot=Qdf.T, Qddot=Qddf.T,
                                                             morphology=self.seed.genes[0:2],
                                                             parameters=self.model.parameter_values,
                                                             aero_state=self.aero_state_guess(Qf, Qdf).get(
                                                                 "aero", np.zeros((n, 0))).T)["joint_torque"]).T
        loads = self._motion.map(n)(c=c.T, cd=cd.T, cdd=cdd.T, tau=tau[:, :2].T, gear_ratios=gear,
                                    linkage_lengths=lengths, drive_parameters=values)
        output_power = np.asarray(loads["tau_u"]).T * np.asarray(loads["ud"]).T
        electrical = np.asarray(loads["electrical_power"]).T
        wrist_power = tau[:, 2:] * Qdf[:, WRIST_JOINTS]
        return self.points.assemble(
            body_acc=Qdd[:, :N_BODY], drive_acc=cdd, wrist_acc=Qdd[:, WRIST_JOINTS],
            wrist_plus=np.maximum(wrist_power, 0), wrist_minus=np.maximum(-wrist_power, 0),
            output_plus=np.maximum(output_power, 0), output_minus=np.maximum(-output_power, 0),
            electrical_plus=np.maximum(electrical, 0), electrical_minus=np.maximum(-electrical, 0))

    # -- the NLP ---------------------------------------------------------------------------------------
    def _joint_coordinates(self, x: Any, acc: Any, lengths: Any, bevel_ratio: Any
                           ) -> tuple[Any, Any, Any, dict[str, Any]]:
        """The flight model's Q, Qdot, Qddot and the drive kinematics for SX states, the accelerations (body,
        drive, wrist), the linkage lengths and the bevel ratio."""
        S = self.states
        kin = drive_kinematics(self.drive, x[S["drive"]], x[S["drive_rates"]], acc[N_BODY:N_BODY + N_DRIVE], lengths,
                               bevel_ratio)
        return (ca.vertcat(x[S["body"]], kin["q"], x[S["wrist"]]),
                ca.vertcat(x[S["body_rates"]], kin["qd"], x[S["wrist_rates"]]),
                ca.vertcat(acc[:N_BODY], kin["qdd"], acc[N_BODY + N_DRIVE:]), kin)

    def _limit_rows(self, loads: dict[str, Any], kin: dict[str, Any], Q: Any) -> dict[str, tuple[Any, Any, Any, Any]]:
        """The motor current and rotor speed, the linkage margins and the driven joints' ranges as named rows."""
        mech = self.mechanism
        current, rotor_speed = mech.limits().current_A, mech.limits().rotor_speed_rad_s
        ranges = self.joint_ranges[:2]
        rows = {"motor current": (loads["current"], -current, current, current),
                "rotor speed": (loads["rotor_speed"], -rotor_speed, rotor_speed, rotor_speed),
                "parallel-singularity margin": (kin["motor_jacobian"], mech.min_motor_jacobian, np.inf, 1.0),
                "lever sine": (kin["lever"], -mech.max_lever_sine, mech.max_lever_sine, 1.0),
                "driven joint ranges": (Q[N_BODY:N_BODY + 2], ranges[:, 0], ranges[:, 1], 1.0)}
        if self.free_linkage:   # the fixed design's half-phase bounds keep it; free lengths need the row
            rows["rod closure"] = (kin["closure"], mech.min_closure, np.inf, 1.0)
        return rows

    def _lengths(self, P: Any, parameters: Layout, constants: DriveConstants) -> Any:
        return P[parameters[LINKAGE]] if self.free_linkage else constants.lengths

    def point_model(self, parameters: Layout) -> PointModel:
        S, U = self.states, self.points
        x, u, t, P = ca.SX.sym("x", S.size), ca.SX.sym("u", U.size), ca.SX.sym("t"), ca.SX.sym("P", parameters.size)
        K = self.constant_symbols()
        vehicle, k = self._split_constants(K)
        gear = P[parameters[GEAR_RATIOS]]
        acc = ca.vertcat(*(u[U[name]] for name in self.ACCELERATIONS))
        Q, Qd, Qdd, kin = self._joint_coordinates(x, acc, self._lengths(P, parameters, k), k.bevel_ratio)
        reaction, tau, aero_rate = self.model.body_reaction_and_torque(Q, Qd, Qdd, P[parameters["morphology"]], vehicle,
                                                                       self.aero_symbols(x))
        loads = motor_loads(self.drive, self.motor, kin, tau[0], tau[1], u[U["output_plus"]], u[U["output_minus"]],
                            gear, k)
        limits = self._limit_rows(loads, kin, Q)
        path = stack_rows({
            "body reaction": (reaction, 0.0, 0.0, self.reaction_scale),
            "wrist power split": (u[U["wrist_plus"]] - u[U["wrist_minus"]] - tau[2:] * x[S["wrist_rates"]],
                                  0.0, 0.0, POWER_SCALE_W),
            "output power split": (u[U["output_plus"]] - u[U["output_minus"]] - loads["output_power"], 0.0, 0.0,
                                   POWER_SCALE_W),
            "electrical power split": (u[U["electrical_plus"]] - u[U["electrical_minus"]] - loads["electrical_power"],
                                       0.0, 0.0, POWER_SCALE_W),
            **limits, **self.objective.point_rows(self._objective_quantities(loads), self._peak(P, parameters))})
        electrical, wrist = ca.sum1(u[U["electrical_plus"]]), ca.sum1(u[U["wrist_plus"]] + u[U["wrist_minus"]])
        quantities = {**self._objective_quantities(loads), "output_power": ca.sum1(u[U["output_plus"]]),
                      "wrist_power": 2.0 * wrist}
        integrands = ca.vertcat(electrical + 2.0 * wrist, self.rho * ca.sumsqr(Qdd[N_BODY:]),
                                *self.objective.point_integrands(self, quantities))
        rates = ca.vertcat(x[S["body_rates"]], x[S["drive_rates"]], x[S["wrist_rates"]])
        function = ca.Function("mechanism_point", [x, u, t, P, K], [ca.vertcat(rates, acc, aero_rate), path.expression,
                                                                     integrands])
        return point_model_of(function, path, *self._limit_checks(parameters), constants=self.constants)

    def _limit_checks(self, parameters: Layout) -> tuple[ca.Function, Rows]:
        """The motor and linkage limits of the interpolated state and its slope, checked between the points
        (limits at the points only let current peak 28 % above it between them); the split complementary."""
        S = self.states
        x, dxds, t = ca.SX.sym("x", S.size), ca.SX.sym("dxds", S.size), ca.SX.sym("t")
        P, K = ca.SX.sym("P", parameters.size), self.constant_symbols()
        vehicle, k = self._split_constants(K)
        xdot = dxds / P[parameters.index("T")]
        Q, Qd, Qdd, kin = self._joint_coordinates(x, xdot[S["body_rates"].start:S["wrist_rates"].stop],
                                                  self._lengths(P, parameters, k),
                                                  k.bevel_ratio)
        _, tau, _ = self.model.body_reaction_and_torque(Q, Qd, Qdd, P[parameters["morphology"]], vehicle,
                                                        self.aero_symbols(x))
        loads = self._complementary_loads(kin, tau, P[parameters[GEAR_RATIOS]], k)
        limits = self._limit_rows(loads, kin, Q)
        power = self.mechanism.limits().electrical_power_W
        checked = stack_rows({"motor current": limits.pop("motor current"), "rotor speed": limits.pop("rotor speed"),
                              "electrical power": (loads["electrical_power"], -np.inf, power, power), **limits,
                              **self.objective.point_rows(self._objective_quantities(loads), self._peak(P, parameters))})
        return ca.Function("mechanism_limits", [x, dxds, t, P, K], [checked.expression]), checked

    def _objective_quantities(self, loads: dict[str, Any]) -> dict[str, Any]:
        return {"current": loads["current"], "current_scale": self.mechanism.limits().current_A}

    @staticmethod
    def _peak(P: Any, parameters: Layout) -> Any:
        """The peak-current objective's global variable, where the problem has it."""
        return P[parameters.index(PEAK_CURRENT)] if PEAK_CURRENT in parameters.names else None

    def _complementary_loads(self, kin: dict[str, Any], tau: Any, gear: Any, k: DriveConstants) -> dict[str, Any]:
        """Motor loads with the output-power split taken complementary (what the optimum makes it): for
        numeric evaluation and the between-point checks, where the split is no variable."""
        power = motor_loads(self.drive, self.motor, kin, tau[0], tau[1], 0, 0, gear, k)["output_power"]
        return motor_loads(self.drive, self.motor, kin, tau[0], tau[1], ca.fmax(power, 0), ca.fmax(-power, 0), gear, k)

    def gear_ratio_bounds(self) -> np.ndarray:
        """(front, rear) x (lower, upper) gear ratios this problem allows."""
        return np.array([self.mechanism.gear_ratio_range(name) for name in ("front", "rear")], dtype=float)

    def _gear_ratio_guess(self) -> np.ndarray:
        bounds = self.gear_ratio_bounds()
        return np.clip(self._gear_ratio_start, bounds[:, 0], bounds[:, 1])

    def parameters(self) -> dict[str, GlobalVariable]:
        """The gear ratio of each mechanism's gearheads (front, rear), within the motor's ``gear_ratio_range``
        or the settings' ``gear_ratio_bounds`` (equal bounds fix it)."""
        bounds, guess = self.gear_ratio_bounds(), self._gear_ratio_guess()
        # scaled by the motor's nominal ratio, not the bounds: one interval Function serves every range
        ratios = {GEAR_RATIOS: (bounds[:, 0], bounds[:, 1], guess, np.full(2, self.motor.gear_ratio))}
        return ratios | ({LINKAGE: linkage_variable(self.mechanism)} if self.free_linkage else {})

    def held_controls(self) -> np.ndarray:
        return self.points.indices("drive_acc", "wrist_acc")

    def periodic_shift(self, period: Any) -> Any:
        """``V T`` on the forward position and the turns a revolving crank gains; every other state periodic."""
        turns = self._crank_guess.turns
        S = self.states
        return ca.vertcat(self.settings.speed_m_s * period, ca.SX.zeros(N_BODY - 1), ca.DM(turns),
                          ca.SX.zeros(S.size - S["drive"].stop))

    def boundary_constraints(self, problem: TranscribedProblem, X0: Any, means: Any, scale: np.ndarray) -> None:
        """Phase: a revolving front crank starts at its guess's angle, an oscillating one at rest."""
        if self.mechanism.front_crank == "revolving":
            start = float(self._crank_guess.motion(np.array([0.0]))[0][0, 0])
            problem.constrain("phase", X0[self.states.index("drive")], start, start, 1.0)
        else:
            rate = self.states.index("drive_rates")
            problem.constrain("phase", X0[rate], 0.0, 0.0, scale[rate])
        self.pin_start_position(problem, X0)
        if self.free_linkage:
            constrain_rod_condition(problem, problem.physical(LINKAGE))
