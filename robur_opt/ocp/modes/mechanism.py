"""Mechanism in the loop: the periodic wingbeat with dihedral and shoulder incidence made by the linkage.

The free-flight problem of :mod:`robur_opt.ocp.periodic_flight` with the two driven joints replaced by the
mechanisms' crank inputs (:mod:`robur_opt.models.drive_model`).  States: body ``(x, z, pitch)``, drive
coordinates ``(alpha_f, phi_f, alpha_r, phi_r)``, the wrist joints ``(sweep, incidence)``, and their rates.
Controls: the six drive and wrist accelerations, piecewise constant per interval.  Point variables also hold
the power splits: of the wrist joints' mechanical power (as in the free-joint problem), of each motor's
output power ``o+ - o- = tau_u udot`` and of its electrical power ``e+ - e- = P_elec``.

* Each crank either *revolves* (``alpha(T) = alpha(0) +- 2 pi``) or *oscillates* (``alpha`` periodic); the
  choice is discrete, so it is a setting and :func:`robur_opt.ocp.mechanism_run.solve_mechanism_wingbeat`
  solves the combinations asked for and keeps the best converged and verified one: the optimum chooses.
* Design variables: the gear ratio ``n`` of each mechanism's gearheads (front, rear) within the motor's
  ``gear_ratio_range`` (``MechanismSettings.gear_ratio_bounds``; equal bounds fix it), in the parameter
  vector after period, morphology and pitch (:data:`GEAR_RATIOS`).
* Path constraints: the motors' current ``|i| <= i_max`` and rotor speed ``|n udot| <= speed_max``, electrical
  power ``e+ <= P_max`` (a bound), the distance to the parallel singularity ``1 + J_phi >= margin``, the
  lever sine ``|(L - lambda)/(2 a)| <= max`` (keeps ``theta = asin(.)`` regular), and the joint ranges of
  dihedral and shoulder incidence; the half-phase stays where every mean input angle assembles.
* Objective: ``mean(sum_motors e+ + 2 sum_wrist |tau qdot|)``: the four motors' electrical power with no
  regeneration (nothing on board stores energy), plus the wrist joints' mechanical power (their actuators
  are not modelled), plus the same small acceleration regularisation on the four joints.
* Phase: a revolving front crank starts at its seed angle; an oscillating one at rest (``alpha_f'(0) = 0``).
* The limits are also checked *between* the collocation points (each interval's start, where the held
  accelerations jump, and the midpoints of its nodes; see :class:`robur_opt.ocp.collocation.PointModel`):
  with limits at the points only, the optimum put current peaks 28 % above the limit between them.  The
  OCP holds current, speed and power ``limit_margin`` (2 %) below the limits; re-simulation checks the limits.

Verification re-simulates the body with the joint motion the mechanism makes and checks, besides the
periodicity and the power, the motor and linkage limits with the export's own check
(:func:`robur_opt.models.motor_drive.motor_feasibility`, see :mod:`robur_opt.ocp.mechanism_report`).
"""

from __future__ import annotations

import math
from typing import Any, Callable

import casadi as ca
import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.models.drive_model import drive_kinematics, motor_loads
from robur_opt.models.dynamics import N_BODY, FlightModel, body_reaction_scale
from robur_opt.models.linkage import LinkageConfigurationError
from robur_opt.models.linkage_trajectory import crank_trajectory
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.motor_drive import MotorTrajectory, crank_motion_feasibility, mechanism_motors, turns_per_period
from robur_opt.ocp.collocation import Collocation, PointModel
from robur_opt.ocp.mechanism_report import mechanism_record, verification_limits
from robur_opt.ocp.mechanism_settings import MechanismSettings
from robur_opt.ocp.periodic_flight import FlightOCPSettings, PeriodicFlightOCP, Seed
from robur_opt.periodic_signal import FourierSeries

GUESS_HARMONICS = 6   # the guess's crank inputs keep what a coarse collocation grid can follow
N_DRIVE = 4
N_Q = N_BODY + N_DRIVE + 2           # body, drive coordinates, wrist joints
N_U = N_Q + 4 + 16                   # accelerations, wrist split (2 x 2), motor splits o+/o-/e+/e- (4 x 4)
ACC, WRIST_PLUS, WRIST_MINUS = slice(0, N_Q), slice(N_Q, N_Q + 2), slice(N_Q + 2, N_Q + 4)
O_PLUS, O_MINUS = slice(N_Q + 4, N_Q + 8), slice(N_Q + 8, N_Q + 12)
E_PLUS, E_MINUS = slice(N_Q + 12, N_Q + 16), slice(N_Q + 16, N_Q + 20)
GEAR_RATIOS = slice(4, 6)   # in the parameter vector P: (period, area, aspect ratio, pitch, gear ratios)


ReferenceMotion = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""``s -> (Q, Qdot, Qddot)`` (n x 7 each, the flight model's coordinates) at normalised times: what to start
from (a free-joint solution's :meth:`OCPSolution.coordinates`, or the seed sinusoid in straight flight)."""


class MechanismFlightOCP(PeriodicFlightOCP):
    """Free flight with the linkage and motors in the loop (see the module docstring)."""

    objective_description = ("mean of the four motors' electrical power without regeneration (sum e+, "
                             "e+ - e- = R i^2 + rotor power) plus 2 sum |tau qdot| of the wrist joints; "
                             "plus rho mean(sum qddot^2) reported as regularisation_W")

    def __init__(self, model: FlightModel, settings: FlightOCPSettings, transcription: Collocation, seed: Seed,
                 mechanism: MechanismSettings | None = None, reference: ReferenceMotion | None = None) -> None:
        if settings.wind_tunnel or settings.sinusoidal_joints:
            raise UserInputError("the mechanism-in-the-loop problem is a free-flight problem with general joints: "
                             "wind_tunnel and sinusoidal_joints must be off")
        super().__init__(model, settings, transcription, seed)
        self.mechanism = mechanism or MechanismSettings()
        self.drive, self.motor = self.mechanism.drive, self.mechanism.motor
        self.reference = reference or self._seed_reference
        self._drive_guess = self._fit_drive_guess()
        c, cd, cdd = (ca.SX.sym(n, N_DRIVE) for n in ("c", "cd", "cdd"))
        tau, gear = ca.SX.sym("tau", 2), ca.SX.sym("gear_ratios", 2)
        kin = drive_kinematics(self.drive, c, cd, cdd)
        loads = self._complementary_loads(kin, tau, gear)
        self._motion = ca.Function("drive_motion", [c, cd, cdd, tau, gear],
                                   [kin["q"], kin["qd"], kin["qdd"], kin["u"], kin["ud"], kin["udd"], loads["tau_u"],
                                    loads["current"], loads["electrical_power"], kin["motor_jacobian"], kin["lever"]],
                                   ["c", "cd", "cdd", "tau", "gear_ratios"],
                                   ["q", "qd", "qdd", "u", "ud", "udd", "tau_u", "current", "electrical_power",
                                    "motor_jacobian", "lever"])

    compiles_on_first_use = False   # measured: 7 min 49 s of gcc at 3.7 GB for a 1.9x faster iteration

    # -- sizes, bounds, scales -------------------------------------------------------------------
    @property
    def joints_are_states(self) -> bool:
        return False

    def sizes(self) -> tuple[int, int, int]:
        return 2 * N_Q, N_U, 2

    def _state_info(self) -> dict[str, np.ndarray]:
        ocp = self.config["ocp"]
        rate = ocp["joint_rate_limit_rad_s"]
        omega = 2.0 * math.pi * self.seed.genes[2]
        v = self.settings.speed_m_s
        phi_max = [self.drive.front.max_half_phase(), self.drive.rear.max_half_phase()]
        drive_lower = [-np.inf, -phi_max[0], -np.inf, -phi_max[1]]
        drive_upper = [np.inf, phi_max[0], np.inf, phi_max[1]]
        wrist = self.joint_ranges[2:]
        lower = np.concatenate([[-np.inf, -np.inf, ocp["pitch_range_rad"][0]], drive_lower, wrist[:, 0],
                                [0.0, -np.inf, -np.inf], -rate * np.ones(6)])
        upper = np.concatenate([[np.inf, np.inf, ocp["pitch_range_rad"][1]], drive_upper, wrist[:, 1],
                                [4.0 * v, np.inf, np.inf], rate * np.ones(6)])
        scale = np.concatenate([[v / self.seed.genes[2], 0.1, 0.1], np.ones(6), [v, 1.0, 1.0], omega * np.ones(6)])
        return {"lower": lower, "upper": upper, "scale": scale}

    def _point_info(self) -> dict[str, np.ndarray]:
        omega = 2.0 * math.pi * self.seed.genes[2]
        lower = np.concatenate([-np.inf * np.ones(N_Q), np.zeros(20)])
        upper = np.inf * np.ones(N_U)
        upper[E_PLUS] = self.mechanism.limits()[2]
        if not self.settings.folding:
            lower[N_Q - 2] = upper[N_Q - 2] = 0.0
        scale = np.concatenate([[omega, omega, omega**2 * 0.1], omega**2 * np.ones(6), 5.0 * np.ones(20)])
        return {"lower": lower, "upper": upper, "scale": scale}

    # -- the initial guess ---------------------------------------------------------------------------
    def _seed_reference(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        Q, Qd = np.hsplit(self._full_state_guess(s), 2)
        _, _, qdd = self._seed_motion(s)
        return Q, Qd, np.hstack([np.zeros((len(s), N_BODY)), qdd])

    def _fit_drive_guess(self) -> dict[str, Any]:
        """Crank inputs of the reference motion by the closed-form inverse kinematics in the chosen modes,
        as Fourier series (smooth rates and accelerations for the guess)."""
        n = 256
        s = np.arange(n) / n
        Q = self.reference(s)[0]
        period = 1.0 / self.seed.genes[2]
        theta_front, theta_rear = self.drive.mechanism_angles(Q[:, N_BODY], Q[:, N_BODY + 1])
        series, turns = [], []
        for link, theta, mode in ((self.drive.front, theta_front, self.mechanism.front_crank),
                                  (self.drive.rear, theta_rear, self.mechanism.rear_crank)):
            try:
                crank = crank_trajectory(link, s * period, theta, period, mode=mode)
            except LinkageConfigurationError:
                # several reversals per half-stroke: start a revolving crank from the fundamental harmonic
                fundamental = FourierSeries.from_samples(1.0, theta, harmonics=1).value(s)
                try:
                    crank = crank_trajectory(link, s * period, fundamental, period, mode=mode)
                except LinkageConfigurationError as error:
                    raise UserInputError(f"the reference wingbeat cannot start a {mode} crank: {error}") from error
            alpha = np.unwrap(crank.alpha)
            gained = turns_per_period(alpha)
            turns.append(gained)
            series.append(FourierSeries.from_samples(1.0, alpha - gained * s, harmonics=GUESS_HARMONICS))
            series.append(FourierSeries.from_samples(1.0, crank.phi, harmonics=GUESS_HARMONICS))
        return {"series": series, "turns": np.array([turns[0], 0.0, turns[1], 0.0])}

    def _drive_motion_guess(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Drive coordinates and their time derivatives at normalised times ``s`` (n x 4 each)."""
        period = 1.0 / self.seed.genes[2]
        series, turns = self._drive_guess["series"], self._drive_guess["turns"]
        c = np.column_stack([f.value(s) for f in series]) + turns * s[:, None]
        cd = (np.column_stack([f.derivative(s) for f in series]) + turns) / period
        cdd = np.column_stack([f.derivative(s, 2) for f in series]) / period**2
        return c, cd, cdd

    def _state_guess(self, s: np.ndarray) -> np.ndarray:
        Q, Qd, _ = self.reference(s)
        c, cd, _ = self._drive_motion_guess(s)
        return np.hstack([Q[:, :N_BODY], c, Q[:, N_BODY + 2:], Qd[:, :N_BODY], cd, Qd[:, N_BODY + 2:]])

    def _point_guess(self, s: np.ndarray) -> np.ndarray:
        Q, Qd, Qdd = self.reference(s)
        c, cd, cdd = self._drive_motion_guess(s)
        n = len(s)
        gear = self._gear_ratio_guess()
        motion = self._motion.map(n)(c.T, cd.T, cdd.T, np.zeros((2, n)), gear)
        q, qd, qdd = (np.asarray(v).T for v in motion[:3])
        Qf = np.hstack([Q[:, :N_BODY], q, Q[:, N_BODY + 2:]])
        Qdf = np.hstack([Qd[:, :N_BODY], qd, Qd[:, N_BODY + 2:]])
        Qddf = np.hstack([Qdd[:, :N_BODY], qdd, Qdd[:, N_BODY + 2:]])
        _, tau, _, _ = self.model.inverse_dynamics.map(n)(Qf.T, Qdf.T, Qddf.T, self.seed.genes[0:2])
        tau = np.asarray(tau).T
        loads = self._motion.map(n)(c.T, cd.T, cdd.T, tau[:, :2].T, gear)
        output_power = np.asarray(loads[6]).T * np.asarray(loads[4]).T
        electrical = np.asarray(loads[8]).T
        wrist_power = tau[:, 2:] * Qdf[:, N_BODY + 2:]
        acc = np.hstack([Qdd[:, :N_BODY], cdd, Qdd[:, N_BODY + 2:]])
        return np.hstack([acc, np.maximum(wrist_power, 0), np.maximum(-wrist_power, 0),
                          np.maximum(output_power, 0), np.maximum(-output_power, 0),
                          np.maximum(electrical, 0), np.maximum(-electrical, 0)])

    # -- the NLP ---------------------------------------------------------------------------------------
    def _joint_coordinates(self, x: Any, u: Any) -> tuple[Any, Any, Any, dict[str, Any]]:
        """The flight model's Q, Qdot, Qddot and the drive kinematics for SX states and point variables."""
        Q, Qd, acc = x[:N_Q], x[N_Q:], u[ACC]
        drive = slice(N_BODY, N_BODY + N_DRIVE)
        kin = drive_kinematics(self.drive, Q[drive], Qd[drive], acc[drive])
        wrist = slice(N_BODY + N_DRIVE, N_Q)
        return (ca.vertcat(Q[:N_BODY], kin["q"], Q[wrist]), ca.vertcat(Qd[:N_BODY], kin["qd"], Qd[wrist]),
                ca.vertcat(acc[:N_BODY], kin["qdd"], acc[wrist]), kin)

    def _point_model(self, n_params: int) -> PointModel:
        x, u, t, P = ca.SX.sym("x", 2 * N_Q), ca.SX.sym("u", N_U), ca.SX.sym("t"), ca.SX.sym("P", n_params)
        morphology, gear = P[1:3], P[GEAR_RATIOS]
        Q, Qd, Qdd, kin = self._joint_coordinates(x, u)
        reaction, tau, _, _ = self.model.inverse_dynamics(Q, Qd, Qdd, morphology)
        loads = motor_loads(self.drive, self.motor, kin, tau[0], tau[1], u[O_PLUS], u[O_MINUS], gear)
        mech = self.mechanism
        current, rotor_speed, _ = mech.limits()
        ranges = self.joint_ranges[:2]
        pieces = [  # (expression, lower, upper, scale)
            (reaction, 0.0, 0.0, body_reaction_scale(self.model.weight_N(self.seed.genes[0]))),
            (u[WRIST_PLUS] - u[WRIST_MINUS] - tau[2:] * Qd[N_BODY + 2:], 0.0, 0.0, 5.0),
            (u[O_PLUS] - u[O_MINUS] - loads["output_power"], 0.0, 0.0, 5.0),
            (u[E_PLUS] - u[E_MINUS] - loads["electrical_power"], 0.0, 0.0, 5.0),
            (loads["current"], -current, current, current),
            (loads["rotor_speed"], -rotor_speed, rotor_speed, rotor_speed),
            (kin["motor_jacobian"], mech.min_motor_jacobian, np.inf, 1.0),
            (kin["lever"], -mech.max_lever_sine, mech.max_lever_sine, 1.0),
            (Q[N_BODY:N_BODY + 2], ranges[:, 0], ranges[:, 1], 1.0),
        ]
        path, lower, upper, scale = _stack(pieces)
        integrands = ca.vertcat(ca.sum1(u[E_PLUS]) + 2.0 * ca.sum1(u[WRIST_PLUS] + u[WRIST_MINUS]),
                                self.rho * ca.sumsqr(Qdd[N_BODY:]))
        function = ca.Function("mechanism_point", [x, u, t, P], [ca.vertcat(x[N_Q:], u[ACC]), path, integrands])
        check, check_bounds = self._limit_checks(n_params)
        return PointModel(function, lower, upper, scale, check, *check_bounds)

    def _limit_checks(self, n_params: int) -> tuple[ca.Function, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The motor and linkage limits as a function of the interpolated state and its slope, checked
        between the collocation points: with limits at the points only, the optimum put current peaks
        28 % above the limit midway between them (N = 20).  The accelerations are the slope of the rate
        polynomials (the held controls, for the drive), the output-power split is taken complementary."""
        x, dxds, t, P = ca.SX.sym("x", 2 * N_Q), ca.SX.sym("dxds", 2 * N_Q), ca.SX.sym("t"), ca.SX.sym("P", n_params)
        xdot = dxds / P[0]
        u = ca.vertcat(xdot[N_Q:], ca.SX.zeros(N_U - N_Q))
        Q, Qd, Qdd, kin = self._joint_coordinates(x, u)
        _, tau, _, _ = self.model.inverse_dynamics(Q, Qd, Qdd, P[1:3])
        loads = self._complementary_loads(kin, tau, P[GEAR_RATIOS])
        mech = self.mechanism
        current, rotor_speed, power = mech.limits()
        ranges = self.joint_ranges[:2]
        pieces = [
            (loads["current"], -current, current, current),
            (loads["rotor_speed"], -rotor_speed, rotor_speed, rotor_speed),
            (loads["electrical_power"], -np.inf, power, power),
            (kin["motor_jacobian"], mech.min_motor_jacobian, np.inf, 1.0),
            (kin["lever"], -mech.max_lever_sine, mech.max_lever_sine, 1.0),
            (Q[N_BODY:N_BODY + 2], ranges[:, 0], ranges[:, 1], 1.0),
        ]
        values, *bounds = _stack(pieces)
        return ca.Function("mechanism_limits", [x, dxds, t, P], [values]), tuple(bounds)

    def _complementary_loads(self, kin: dict[str, Any], tau: Any, gear: Any) -> dict[str, Any]:
        """Motor loads with the output-power split taken complementary (what the optimum makes it): for
        numeric evaluation and the between-point checks, where the split is no variable."""
        power = motor_loads(self.drive, self.motor, kin, tau[0], tau[1], 0, 0, gear)["output_power"]
        return motor_loads(self.drive, self.motor, kin, tau[0], tau[1], ca.fmax(power, 0), ca.fmax(-power, 0), gear)

    def gear_ratio_bounds(self) -> np.ndarray:
        """(front, rear) x (lower, upper) gear ratios this problem allows."""
        return np.array([self.mechanism.gear_ratio_range(name) for name in ("front", "rear")], dtype=float)

    def _gear_ratio_guess(self) -> np.ndarray:
        bounds = self.gear_ratio_bounds()
        return np.clip(self.motor.gear_ratio, bounds[:, 0], bounds[:, 1])

    def design_parameters(self) -> dict[str, tuple[Any, Any, np.ndarray, Any]]:
        """The gear ratio of each mechanism's gearheads (front, rear), within the motor's ``gear_ratio_range``
        or the settings' ``gear_ratio_bounds`` (equal bounds fix it)."""
        bounds, guess = self.gear_ratio_bounds(), self._gear_ratio_guess()
        # scaled by the motor's nominal ratio, not the bounds: one interval Function serves every range
        return {"gear_ratios": (bounds[:, 0], bounds[:, 1], guess, np.full(2, self.motor.gear_ratio))}

    def _held_controls(self) -> np.ndarray:
        return np.arange(N_BODY, N_Q)   # drive and wrist accelerations

    def _periodic_shift(self, period: Any) -> Any:
        turns = self._drive_guess["turns"]
        return ca.vertcat(self.settings.speed_m_s * period, ca.SX.zeros(N_BODY - 1), ca.DM(turns),
                          ca.SX.zeros(2 + N_Q))

    def _constrain_phase(self, problem: Any, X0: Any, scale: np.ndarray) -> None:
        if self.mechanism.front_crank == "revolving":
            start = float(self._drive_motion_guess(np.array([0.0]))[0][0, 0])
            problem.constrain("phase", X0[N_BODY], start, start, 1.0)
        else:
            problem.constrain("phase", X0[N_Q + N_BODY], 0.0, 0.0, scale[N_Q + N_BODY])

    # -- what a solution means ---------------------------------------------------------------------
    def _states_at(self, solution: Any, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States and their time derivatives at normalised times ``s`` (collocation polynomials)."""
        col = self.transcription
        return (col.interpolate(solution.start, solution.points, s),
                col.interpolate(solution.start, solution.points, s, derivative=1) / solution.period_s)

    @staticmethod
    def _drive_of(x: np.ndarray, xdot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        drive, rates = slice(N_BODY, N_BODY + N_DRIVE), slice(N_Q + N_BODY, N_Q + N_BODY + N_DRIVE)
        return x[:, drive], x[:, rates], xdot[:, rates]

    def coordinates(self, solution: Any, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, xdot = self._states_at(solution, s)
        c, cd, cdd = self._drive_of(x, xdot)
        q, qd, qdd = (np.asarray(v).T for v in self._motion.map(len(s))(c.T, cd.T, cdd.T, np.zeros((2, len(s))),
                                                                      self._gear_ratio_guess())[:3])
        wrist, wrist_rate = slice(N_BODY + N_DRIVE, N_Q), slice(N_Q + N_BODY + N_DRIVE, 2 * N_Q)
        Q = np.hstack([x[:, :N_BODY], q, x[:, wrist]])
        Qd = np.hstack([x[:, N_Q:N_Q + N_BODY], qd, x[:, wrist_rate]])
        Qdd = np.hstack([xdot[:, N_Q:N_Q + N_BODY], qdd, xdot[:, wrist_rate]])
        return Q, Qd, Qdd

    def motors(self, solution: Any, s: np.ndarray, tau: np.ndarray) -> dict[str, np.ndarray]:
        """Motor angles, speeds, accelerations, output torques, currents (driving reflection, as in the OCP)
        and electrical powers at normalised times ``s`` for one-wing joint torques ``tau`` (n x 4)."""
        c, cd, cdd = self._drive_of(*self._states_at(solution, s))
        out = self._motion.map(len(s))(c.T, cd.T, cdd.T, tau[:, :2].T, solution.design["gear_ratios"])
        names = ("u", "ud", "udd", "tau_u", "current", "electrical_power", "motor_jacobian", "lever")
        values = dict(zip(names, (np.asarray(v).T for v in out[3:])))
        values["c"] = c
        return values

    def instantaneous_power(self, solution: Any, s: np.ndarray, Qd: np.ndarray, tau: np.ndarray,
                            tau_aero: np.ndarray) -> np.ndarray:
        electrical = self.motors(solution, s, tau)["electrical_power"]
        wrist = 2.0 * np.sum(np.abs(tau[:, 2:] * Qd[:, N_BODY + 2:]), axis=1)
        return np.sum(np.maximum(electrical, 0.0), axis=1) + wrist

    def extra_series(self, solution: Any, s: np.ndarray, tau: np.ndarray) -> dict[str, np.ndarray]:
        m = self.motors(solution, s, tau)
        return {"drive_coordinates": m["c"], "motor_angle_rad": m["u"], "motor_speed_rad_s": m["ud"],
                "motor_acceleration_rad_s2": m["udd"], "motor_torque_N_m": m["tau_u"], "motor_current_A": m["current"],
                "motor_electrical_W": m["electrical_power"]}

    def drive_feasibility(self, solution: Any, s: np.ndarray, tau: np.ndarray) -> MotorTrajectory:
        """The one feasibility check (:func:`robur_opt.models.motor_drive.motor_feasibility`, as export runs
        it) of the solution's exact drive motion at normalised times ``s`` under one-wing torques ``tau``."""
        m = self.motors(solution, s, tau)
        return crank_motion_feasibility(self.drive, self.chosen_motors(solution), s * solution.period_s,
                                        solution.period_s, m["c"], m["ud"], m["udd"], tau, self.crank_modes)

    @property
    def crank_modes(self) -> dict[str, str]:
        return {"front": self.mechanism.front_crank, "rear": self.mechanism.rear_crank}

    def chosen_motors(self, solution: Any) -> dict[str, BrushlessMotor]:
        """Each mechanism's motor behind the gearhead the solution chose."""
        front, rear = solution.design["gear_ratios"]
        return mechanism_motors(self.motor, {"front": float(front), "rear": float(rear)})

    def verification_extras(self, solution: Any, s: np.ndarray, Qd: np.ndarray, tau: np.ndarray) -> dict[str, Any]:
        """The motor and linkage limits along the re-simulated motion and the decoded dense series."""
        return verification_limits(self, solution, s, Qd, tau)

    def extra_record(self, solution: Any) -> dict[str, Any]:
        return mechanism_record(self, solution)

    def crank_turns(self) -> np.ndarray:
        """Turns gained per beat by the drive coordinates [rad] (2 pi on a revolving crank's alpha)."""
        return self._drive_guess["turns"]


def _stack(pieces: list[tuple[Any, Any, Any, Any]]) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
    """``(expression, lower, upper, scale)`` pieces as one expression and its bound and scale vectors."""
    expression = ca.vertcat(*[p[0] for p in pieces])
    lower, upper, scale = (np.concatenate([np.broadcast_to(np.asarray(p[i], float), (p[0].shape[0],)) for p in pieces])
                           for i in (1, 2, 3))
    return expression, lower, upper, scale
