"""What a solved mechanism-in-the-loop beat means: the joint motion its drive coordinates make, the motors'
angles, currents and power, the feasibility check export runs, and the records (the decoding half of
:class:`robur_opt.ocp.modes.mechanism.MechanismDrive`)."""

from __future__ import annotations

import functools
from typing import Any, Callable

import numpy as np

from robur_opt.models.dynamics import N_BODY
from robur_opt.models.motor import BrushlessMotor
from robur_opt.models.motor_drive import MotorTrajectory, crank_motion_feasibility, mechanism_motors
from robur_opt.models.wing_drive import WingDrive
from robur_opt.ocp.beat import CollocatedBeat
from robur_opt.ocp.mechanism_report import mechanism_record, verification_limits
from robur_opt.runtime import direct_call

N_DRIVE = 4           # drive coordinates (alpha_f, phi_f, alpha_r, phi_r)
N_WRIST = 2           # wrist joints (sweep, incidence)
GEAR_RATIOS = "gear_ratios"   # the parameter block of the (front, rear) gear ratios
LINKAGE = "linkage_lengths"    # the parameter block of the linkage lengths, when free (LINKAGE_LENGTHS order)
WRIST_JOINTS = slice(N_BODY + 2, N_BODY + 4)   # the wrist joints (sweep, incidence) in the flight model's Q


class MechanismAnswer:
    """The decoding methods of the mechanism mode (mixed into it: they read its drive, motors and states)."""

    states: Any
    drive: WingDrive
    motor: BrushlessMotor

    def _drive_of(self, beat: CollocatedBeat, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Drive coordinates, their rates and accelerations (n x 4 each) at normalised times ``s``."""
        x, xdot = beat.states(s), beat.state_rates(s)
        S = self.states
        return x[:, S["drive"]], x[:, S["drive_rates"]], xdot[:, S["drive_rates"]]

    def coordinates(self, beat: CollocatedBeat, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, xdot = beat.states(s), beat.state_rates(s)
        S = self.states
        c, cd, cdd = x[:, S["drive"]], x[:, S["drive_rates"]], xdot[:, S["drive_rates"]]
        lengths = self._lengths_of(beat)
        if len(s) == 1:   # a re-simulation's right-hand side: one point at a time, called directly
            q, qd, qdd = (v[None, :] for v in self._joint_motion_at_point(c[0], cd[0], cdd[0], lengths,
                                                                           self.drive_parameters.values))
        else:
            out = self._joint_motion.map(len(s))(c=c.T, cd=cd.T, cdd=cdd.T, linkage_lengths=lengths,
                                                 drive_parameters=self.drive_parameters.values)
            q, qd, qdd = (np.asarray(out[name]).T for name in ("q", "qd", "qdd"))
        Q = np.hstack([x[:, S["body"]], q, x[:, S["wrist"]]])
        Qd = np.hstack([x[:, S["body_rates"]], qd, x[:, S["wrist_rates"]]])
        Qdd = np.hstack([xdot[:, S["body_rates"]], qdd, xdot[:, S["wrist_rates"]]])
        return Q, Qd, Qdd

    @functools.cached_property
    def _joint_motion_at_point(self) -> Callable[..., list[np.ndarray]]:
        """The joints of one point's drive coordinates, compiled and called directly (about 5 us a call against
        140 us: a re-simulation's right-hand side).  Not thread-safe."""
        return direct_call(self._joint_motion)

    def motors(self, beat: CollocatedBeat, s: np.ndarray, tau: np.ndarray) -> dict[str, np.ndarray]:
        """Motor angles, speeds, accelerations, output torques, currents (driving reflection, as in the OCP)
        and electrical powers at normalised times ``s`` for one-wing joint torques ``tau`` (n x 4)."""
        c, cd, cdd = self._drive_of(beat, s)
        out = self._motion.map(len(s))(c=c.T, cd=cd.T, cdd=cdd.T, tau=tau[:, :2].T, gear_ratios=beat.design[GEAR_RATIOS],
                                       linkage_lengths=self._lengths_of(beat),
                                       drive_parameters=self.drive_parameters.values)
        names = ("u", "ud", "udd", "tau_u", "current", "electrical_power", "motor_jacobian", "lever")
        values = {name: np.asarray(out[name]).T for name in names}
        values["c"] = c
        return values

    def instantaneous_power(self, beat: CollocatedBeat, s: np.ndarray, Qd: np.ndarray, tau: np.ndarray,
                            tau_aero: np.ndarray) -> np.ndarray:
        electrical = self.motors(beat, s, tau)["electrical_power"]
        wrist = 2.0 * np.sum(np.abs(tau[:, 2:] * Qd[:, WRIST_JOINTS]), axis=1)
        return np.sum(np.maximum(electrical, 0.0), axis=1) + wrist

    def extra_series(self, beat: CollocatedBeat, s: np.ndarray, tau: np.ndarray) -> dict[str, np.ndarray]:
        m = self.motors(beat, s, tau)
        return {"drive_coordinates": m["c"], "motor_angle_rad": m["u"], "motor_speed_rad_s": m["ud"],
                "motor_acceleration_rad_s2": m["udd"], "motor_torque_N_m": m["tau_u"], "motor_current_A": m["current"],
                "motor_electrical_W": m["electrical_power"]}

    def drive_feasibility(self, beat: CollocatedBeat, s: np.ndarray, tau: np.ndarray) -> MotorTrajectory:
        """The one feasibility check (:func:`robur_opt.models.motor_drive.motor_feasibility`, as export runs
        it) of the beat's exact drive motion at normalised times ``s`` under one-wing torques ``tau``."""
        m = self.motors(beat, s, tau)
        return crank_motion_feasibility(self.chosen_drive(beat), self.chosen_motors(beat), s * beat.period_s,
                                        beat.period_s,
                                        m["c"], m["ud"], m["udd"], tau, self.crank_modes)

    @property
    def crank_modes(self) -> dict[str, str]:
        return {"front": self.mechanism.front_crank, "rear": self.mechanism.rear_crank}

    def _lengths_of(self, beat: CollocatedBeat) -> np.ndarray:
        """The beat's linkage lengths (6, :data:`LINKAGE_LENGTHS` order): its own when free, else the drive's."""
        return np.asarray(beat.design[LINKAGE], float) if self.free_linkage else self.drive.lengths

    def chosen_drive(self, beat: CollocatedBeat) -> WingDrive:
        """The drive with the beat's linkage lengths (the given drive when they are fixed)."""
        return self.drive.with_lengths(beat.design[LINKAGE]) if self.free_linkage else self.drive

    def chosen_motors(self, beat: CollocatedBeat) -> dict[str, BrushlessMotor]:
        """Each mechanism's motor behind the gearhead the beat chose."""
        front, rear = beat.design[GEAR_RATIOS]
        return mechanism_motors(self.motor, {"front": float(front), "rear": float(rear)})

    def verification_extras(self, beat: CollocatedBeat, dense: dict[str, np.ndarray], s: np.ndarray, Qd: np.ndarray,
                            tau: np.ndarray) -> dict[str, Any]:
        """The motor and linkage limits along the re-simulated motion and the decoded dense series."""
        return verification_limits(self, beat, dense, s, Qd, tau)

    def extra_record(self, beat: CollocatedBeat, dense: dict[str, np.ndarray], specific_power_W_per_kg: float
                     ) -> dict[str, Any]:
        return mechanism_record(self, beat, dense, specific_power_W_per_kg)

    def crank_turns(self) -> np.ndarray:
        """Turns gained per beat by the drive coordinates [rad] (2 pi on a revolving crank's alpha)."""
        return self._crank_guess.turns
