"""A solved beat's body re-simulated by an independent adaptive integrator: the joints follow the solution's
collocation polynomials (angles, rates and accelerations) or its mode's own coordinates (sinusoids, the
mechanism), and the body (with the aerodynamic model's states, if any) answers through the flight model's
forward dynamics, integrated by scipy's DOP853 one collocation interval at a time (the held accelerations
jump between intervals).  What the verification and the stability analysis integrate."""

from __future__ import annotations

from typing import Any

import numpy as np

from robur_opt.models.dynamics import N_BODY
from robur_opt.ocp.solution import OCPSolution

RESIMULATION_TOLERANCE = 1e-9
"""DOP853's relative and absolute tolerance.  Integrated piece by piece (one collocation interval each), the
default free-flight answer at 10 m/s re-simulates to 3e-12 of the power and 1e-6 of the residual found at
1e-12; one integration across the intervals' jumps took 10x the right-hand sides and came to 5e-10 and 5e-4."""


def beat_bump(phase: float, period: float) -> tuple[float, float, float]:
    """``(1 - cos 2 pi phase) / 2`` over one beat (phase in [0, 1]) with its time derivatives [1/s, 1/s^2]: a
    joint offset that starts and ends the beat at zero with zero rate, so that beats modulated one by one
    join without a jump in angle or rate."""
    omega = 2.0 * np.pi / period
    angle = 2.0 * np.pi * phase
    return 0.5 * (1.0 - np.cos(angle)), 0.5 * omega * np.sin(angle), 0.5 * omega**2 * np.cos(angle)


class ResimulationFailed(RuntimeError):
    """The integrator gave up (its message)."""


class BodyResimulation:
    """The body's (and the aerodynamic states') motion under a solution's joints (module docstring); the
    state is ``(x, z, pitch, xdot, zdot, pitchdot, aerodynamic states...)``."""

    def __init__(self, solution: OCPSolution) -> None:
        self.solution, self.mode, self.beat = solution, solution.mode, solution.beat
        self.model = self.mode.model
        self.period, self.morphology = solution.period_s, solution.morphology
        self.intervals = self.beat.transcription.intervals
        if self.mode.joints_are_states:   # the joint polynomials, once (else coordinates() derives the joints)
            col, beat = self.beat.transcription, self.beat
            joint, rate = self.mode.states["joints"], self.mode.states["joint_rates"]
            self._n_joints = joint.stop - joint.start
            values = col.polynomial(beat.start, beat.points)
            slope = col.polynomial(beat.start, beat.points, derivative=1)[:, :, rate] / self.period
            slope = np.concatenate([np.zeros_like(slope[:, :1]), slope], axis=1)   # padded to the values' degree
            # angles, rates and accelerations side by side: one product per evaluation
            self._stacked = np.concatenate([values[:, :, joint], values[:, :, rate], slope], axis=2)
            self._exponents = np.arange(self._stacked.shape[1] - 1, -1, -1)

    def piece_time(self, t: float, piece: int) -> tuple[int, float]:
        """Interval and normalised time of time ``t`` inside integration piece ``piece`` (interval ``piece % N``
        of period ``piece // N``), also at its ends; just inside its start where the interval's own polynomial
        is evaluated through the mode (a boundary belongs to the interval ending there)."""
        intervals = self.intervals
        k = piece % intervals
        s = min(max(t / self.period - piece // intervals, k / intervals), (k + 1) / intervals)
        return k, (max(s, (k + 1e-9) / intervals) if not self.mode.joints_are_states else s)

    def joints(self, t: float, piece: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The joints at time ``t`` inside integration piece ``piece``, from that interval's polynomial (the
        accelerations jump at its ends)."""
        k, s = self.piece_time(t, piece)
        if not self.mode.joints_are_states:   # analytic sinusoids, or joints made by the mechanism
            Q, Qd, Qdd = self.solution.coordinates(np.array([s]))
            return Q[0, N_BODY:], Qd[0, N_BODY:], Qdd[0, N_BODY:]
        # the interval and local time of col.interval_of, for one scalar time without numpy's overhead
        row = ((s * self.intervals - k) ** self._exponents) @ self._stacked[k]
        n = self._n_joints
        return row[:n], row[n:2 * n], row[2 * n:]

    def start_state(self) -> np.ndarray:
        """The solution's own state at t = 0."""
        Q0, Qd0, _ = self.solution.coordinates(np.array([0.0]))
        return np.concatenate([Q0[0, :N_BODY], Qd0[0, :N_BODY], self.mode.aero_states(self.beat, np.array([0.0]))[0]])

    def breaks(self, periods: int) -> np.ndarray:
        """The integration pieces' ends over ``periods`` periods (one collocation interval each)."""
        return np.linspace(0.0, periods * self.period, periods * self.intervals + 1)

    def simulate(self, y0: np.ndarray, periods: int, t_eval: np.ndarray,
                 modulation: np.ndarray | None = None) -> np.ndarray:
        """The states at ``t_eval`` (increasing, within ``periods`` periods from 0) from ``y0``: (len x states).
        ``modulation`` (periods x 4, radians): each beat's joint angles raised by that beat's row times
        :func:`beat_bump` (what a beat-to-beat controller commands: :mod:`robur_opt.control.beat_to_beat`).
        Raises :class:`ResimulationFailed`."""
        # here, not at the top: scipy.integrate takes most of a second to import, and a solve imports it on a
        # second thread while IPOPT runs (robur_opt.runtime.background_import)
        from scipy.integrate import solve_ivp

        rhs = self._rhs(None if modulation is None else np.asarray(modulation, float).reshape(periods, -1))
        breaks = self.breaks(periods)
        owner = np.minimum(np.searchsorted(breaks, t_eval, side="right") - 1, len(breaks) - 2)
        state, samples = np.asarray(y0, float), []
        for piece in range(len(breaks) - 1):
            owned = t_eval[owner == piece]
            end = breaks[piece + 1]
            times = owned if owned.size and owned[-1] == end else np.append(owned, end)   # the piece's end too
            simulation = solve_ivp(rhs, (breaks[piece], end), state, method="DOP853", t_eval=times, args=(piece,),
                                   rtol=RESIMULATION_TOLERANCE, atol=RESIMULATION_TOLERANCE)
            if not simulation.success:
                raise ResimulationFailed(simulation.message)
            state = simulation.y[:, -1]
            samples.append(simulation.y[:, :owned.size])
        return np.concatenate(samples, axis=1).T

    def period_map(self, y0: np.ndarray, periods: int = 1, modulation: np.ndarray | None = None) -> np.ndarray:
        """The state after ``periods`` periods from ``y0`` (the Poincare map at the beat's phase), the joints
        modulated as :meth:`simulate` says."""
        return self.simulate(y0, periods, np.array([periods * self.period]), modulation)[-1]

    def _rhs(self, modulation: np.ndarray | None) -> Any:
        model, morphology, period, intervals = self.model, self.morphology, self.period, self.intervals
        body_acceleration, parameters = model.body_acceleration, model.parameter_values
        n_aero, solved_joints = model.n_aero_states, self.joints   # the aerodynamic states, with the body's

        def joints(t: float, piece: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            q, qd, qdd = solved_joints(t, piece)
            if modulation is None:
                return q, qd, qdd
            beat = piece // intervals
            bump, rate, acceleration = beat_bump(t / period - beat, period)
            row = modulation[beat]
            return q + bump * row, qd + rate * row, qdd + acceleration * row

        def rhs(t: float, y: np.ndarray, piece: int) -> np.ndarray:
            q, qd, qdd = joints(t, piece)
            if not n_aero:
                body_acc = body_acceleration(np.concatenate([y[:3], q]), np.concatenate([y[3:6], qd]), qdd,
                                             morphology, parameters)[0]
                return np.concatenate([y[3:6], body_acc])
            body_acc, aero_rate = body_acceleration(np.concatenate([y[:3], q]), np.concatenate([y[3:6], qd]), qdd,
                                                    morphology, parameters, y[6:])
            return np.concatenate([y[3:6], body_acc, aero_rate])
        return rhs
