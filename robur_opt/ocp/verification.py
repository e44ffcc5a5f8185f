"""Trust in an OCP answer: re-simulate its controls with an independent adaptive integrator.

Free flight: the joints follow the collocation polynomials of the solution (angles, rates and accelerations);
the body starts from the OCP's initial state and is integrated by scipy's DOP853 (rtol 1e-9), one collocation
interval at a time (the held accelerations jump between intervals), through the forward dynamics of the
flight model for ``periods`` periods.  Reported: the periodicity residual (the largest deviation, after each
period, of pitch [rad], height [m] and body velocities [m/s, rad/s] from the start, and of the mean forward
speed from the target), and the mean power re-computed along the re-simulated motion (a trapezoidal rule on
the samples; where a sample falls on an interval's end, where the power jumps with the held accelerations,
it takes the mean of the two sides).  Wind tunnel: the
cycle-mean body reaction and the power re-evaluated by a fine trapezoidal rule, independent of the
collocation quadrature.  A solution passes when the residual is below ``residual_tolerance`` and the
re-computed power is within ``power_tolerance`` (relative) of the OCP's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robur_opt.models.dynamics import N_BODY, body_reaction_scale
from robur_opt.models.power import power_series
from robur_opt.ocp.solution import OCPSolution

RESIMULATION_TOLERANCE = 1e-9
"""DOP853's relative and absolute tolerance.  Integrated piece by piece (one collocation interval each), the
default free-flight answer at 10 m/s re-simulates to 3e-12 of the power and 1e-6 of the residual found at
1e-12; one integration across the intervals' jumps took 10x the right-hand sides and came to 5e-10 and 5e-4."""


def verify(solution: OCPSolution, periods: int = 3, residual_tolerance: float = 2e-2,
           power_tolerance: float = 0.02, samples_per_period: int = 400) -> dict[str, Any]:
    """Re-simulate and compare; returns the ``verification`` record."""
    mode, beat = solution.mode, solution.beat
    model = mode.model
    period = solution.period_s
    morphology = solution.morphology
    speed = solution.speed_m_s
    if not mode.body_is_free:
        s = np.linspace(0.0, 1.0, 4001)
        Q, Qd, Qdd = solution.coordinates(s)
        out = model.inverse_dynamics.map(len(s))(Q=Q.T, Qdot=Qd.T, Qddot=Qdd.T, morphology=morphology,
                                                  parameters=model.parameter_values,
                                                  aero_state=mode.aero_states(beat, s).T)
        reaction, tau, tau_aero = (np.asarray(out[name]) for name in ("body_reaction", "joint_torque",
                                                                      "aero_joint_torque"))
        mean_reaction = np.trapezoid(reaction, s, axis=1)
        power = np.trapezoid(power_series(tau.T, tau_aero.T, Qd[:, N_BODY:])["abs"], s)
        residual = float(np.max(np.abs(mean_reaction) / body_reaction_scale(solution.total_mass_kg * model.gravity)))
        return _record("cycle-mean body reaction by a 4000-interval trapezoidal rule (scaled by the weight)",
                       residual, power, solution, residual_tolerance, power_tolerance, 1)

    # here, not at the top: scipy.integrate takes most of a second to import, and a solve imports it on a
    # second thread while IPOPT runs (robur_opt.runtime.background_import)
    from scipy.integrate import solve_ivp

    col = beat.transcription
    intervals = col.intervals
    if mode.joints_are_states:   # the joint polynomials, once (else coordinates() derives the joints)
        joint, rate = mode.states["joints"], mode.states["joint_rates"]
        n_joints = joint.stop - joint.start
        values = col.polynomial(beat.start, beat.points)
        slope = col.polynomial(beat.start, beat.points, derivative=1)[:, :, rate] / period
        slope = np.concatenate([np.zeros_like(slope[:, :1]), slope], axis=1)   # padded to the values' degree
        # angles, rates and accelerations side by side: one product per evaluation
        stacked = np.concatenate([values[:, :, joint], values[:, :, rate], slope], axis=2)
        exponents = np.arange(stacked.shape[1] - 1, -1, -1)

    def piece_time(t: float, piece: int) -> tuple[int, float]:
        """Interval and normalised time of time ``t`` inside integration piece ``piece`` (interval ``piece % N``
        of period ``piece // N``), also at its ends; just inside its start where the interval's own polynomial
        is evaluated through the mode (a boundary belongs to the interval ending there)."""
        k = piece % intervals
        s = min(max(t / period - piece // intervals, k / intervals), (k + 1) / intervals)
        return k, (max(s, (k + 1e-9) / intervals) if not mode.joints_are_states else s)

    def joints(t: float, piece: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The joints at time ``t`` inside integration piece ``piece``, from that interval's polynomial (the
        accelerations jump at its ends)."""
        k, s = piece_time(t, piece)
        if not mode.joints_are_states:   # analytic sinusoids, or joints made by the mechanism
            Q, Qd, Qdd = solution.coordinates(np.array([s]))
            return Q[0, N_BODY:], Qd[0, N_BODY:], Qdd[0, N_BODY:]
        # the interval and local time of col.interval_of, for one scalar time without numpy's overhead
        row = ((s * intervals - k) ** exponents) @ stacked[k]
        return row[:n_joints], row[n_joints:2 * n_joints], row[2 * n_joints:]

    body_acceleration, parameters = model.body_acceleration, model.parameter_values
    n_aero = model.n_aero_states   # the aerodynamic model's states, integrated with the body's

    def rhs(t: float, y: np.ndarray, piece: int) -> np.ndarray:
        q, qd, qdd = joints(t, piece)
        if not n_aero:
            body_acc = body_acceleration(np.concatenate([y[:3], q]), np.concatenate([y[3:6], qd]), qdd, morphology,
                                         parameters)[0]
            return np.concatenate([y[3:6], body_acc])
        body_acc, aero_rate = body_acceleration(np.concatenate([y[:3], q]), np.concatenate([y[3:6], qd]), qdd,
                                                morphology, parameters, y[6:])
        return np.concatenate([y[3:6], body_acc, aero_rate])

    Q0, Qd0, _ = solution.coordinates(np.array([0.0]))
    y0 = np.concatenate([Q0[0, :N_BODY], Qd0[0, :N_BODY], mode.aero_states(beat, np.array([0.0]))[0]])
    t_eval = np.linspace(0.0, periods * period, periods * samples_per_period + 1)
    # one integration per interval: the held joint accelerations jump at its ends, and a step across a jump
    # is rejected and retried smaller (twice the right-hand sides of a single integration over the periods)
    breaks = np.linspace(0.0, periods * period, periods * intervals + 1)
    owner = np.minimum(np.searchsorted(breaks, t_eval, side="right") - 1, len(breaks) - 2)
    state, samples = y0, []
    for piece in range(len(breaks) - 1):
        owned = t_eval[owner == piece]
        end = breaks[piece + 1]
        times = owned if owned.size and owned[-1] == end else np.append(owned, end)   # the piece's end state too
        simulation = solve_ivp(rhs, (breaks[piece], end), state, method="DOP853", t_eval=times, args=(piece,),
                               rtol=RESIMULATION_TOLERANCE, atol=RESIMULATION_TOLERANCE)
        if not simulation.success:
            return {"passed": False, "periodicity_residual": float("inf"),
                    "resimulated_specific_power_W_per_kg": float("nan"), "message": simulation.message}
        state = simulation.y[:, -1]
        samples.append(simulation.y[:, :owned.size])
    y = np.concatenate(samples, axis=1).T
    residual = 0.0
    for k in range(1, periods + 1):
        i = k * samples_per_period
        expected = y0.copy()
        expected[0] += speed * k * period
        deviation = np.abs(y[i] - expected)
        residual = max(residual, float(np.max(deviation[1:])), float(abs(y[i, 0] - expected[0]) / (k * period)))
    # the power on the samples: the joint accelerations, hence the torques and the power, jump at the
    # intervals' ends, and a sample falls on every 16th (400 a period, N = 25): there the trapezoidal rule
    # takes the mean of the two sides (one side only was 1 % of a mechanism answer's power)
    position = t_eval / breaks[1]   # in integration pieces
    # each sample's piece (a sample on an end: the piece that ends there), and the samples on inner ends
    piece = np.minimum(np.maximum(np.ceil(position - 1e-9).astype(int) - 1, 0), len(breaks) - 2)
    on_end = np.flatnonzero(np.abs(position - np.round(position)) < 1e-9)
    on_end = on_end[(on_end > 0) & (on_end < len(t_eval) - 1)]   # the span's own ends take their inner side

    def sampled_power(t: np.ndarray, pieces: np.ndarray, states: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """At times ``t``, each inside its piece of ``pieces``, with re-simulated body ``states``: the
        normalised times (in [0, 1]), the rates, the one-wing joint torques and the instantaneous power."""
        s = np.array([piece_time(ti, p)[1] for ti, p in zip(t, pieces)])
        Qs, Qds, Qdds = zip(*(joints(ti, p) for ti, p in zip(t, pieces)))
        Q = np.column_stack([states[:, :3], np.array(Qs)])
        Qd = np.column_stack([states[:, 3:6], np.array(Qds)])
        out = model.dynamics.map(len(t))(Q=Q.T, Qdot=Qd.T, joint_acceleration=np.array(Qdds).T, morphology=morphology,
                                          parameters=model.parameter_values, aero_state=states[:, 6:].T)
        tau, tau_aero = np.asarray(out["joint_torque"]), np.asarray(out["aero_joint_torque"])
        return s, Qd, tau, mode.instantaneous_power(beat, s, Qd, tau.T, tau_aero.T)

    s_eval, Qd, tau, instantaneous = sampled_power(t_eval, piece, y)
    if on_end.size:   # the same samples in the piece that starts there
        _, _, _, after = sampled_power(t_eval[on_end], piece[on_end] + 1, y[on_end])
        instantaneous[on_end] = 0.5 * (instantaneous[on_end] + after)
    power = np.trapezoid(instantaneous, t_eval) / (periods * period)
    extra = mode.verification_extras(beat, solution.dense, s_eval, Qd, tau.T)
    record = extra | _record("max over periods of |state(kT) - state(0)| (pitch rad, z m, velocities m/s and rad/s"
                             + (", the aerodynamic states" if n_aero else "") + ") and of the mean-speed error (m/s)",
                             residual, power, solution, residual_tolerance, power_tolerance, periods)
    record["passed"] = bool(record["passed"] and extra.get("checks_passed", True))
    record["failed_checks"] = record["failed_checks"] + list(extra.get("failed_checks", []))
    return record


def _record(definition: str, residual: float, power: float, solution: OCPSolution, residual_tolerance: float,
            power_tolerance: float, periods: int) -> dict[str, Any]:
    specific = power / solution.total_mass_kg
    power_error = abs(power - solution.mean_power_W) / max(solution.mean_power_W, 1e-9)
    failed = ([] if residual < residual_tolerance else [f"periodicity residual {residual:.3g}"]) + \
        ([] if power_error < power_tolerance else [f"re-simulated power {power_error:.1%} off"])
    return {
        "passed": not failed,
        "failed_checks": failed,   # what made it fail, named (empty when it passed)
        "periodicity_residual": residual,
        "periodicity_residual_definition": definition,
        "resimulated_mean_power_W": power,
        "resimulated_specific_power_W_per_kg": specific,
        "power_relative_error": power_error,
        "periods": periods,
        "integrator": "scipy DOP853, rtol 1e-9" if solution.mode.body_is_free else "trapezoidal rule",
        "tolerances": {"periodicity_residual": residual_tolerance, "power_relative_error": power_tolerance},
    }
