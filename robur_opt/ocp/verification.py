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
from robur_opt.ocp.resimulation import BodyResimulation, ResimulationFailed
from robur_opt.ocp.solution import OCPSolution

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

    body = BodyResimulation(solution)
    piece_time, joints = body.piece_time, body.joints
    y0 = body.start_state()
    t_eval = np.linspace(0.0, periods * period, periods * samples_per_period + 1)
    breaks = body.breaks(periods)
    try:
        y = body.simulate(y0, periods, t_eval)
    except ResimulationFailed as failure:
        return {"passed": False, "periodicity_residual": float("inf"),
                "resimulated_specific_power_W_per_kg": float("nan"), "message": str(failure)}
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
                             + (", the aerodynamic states" if model.n_aero_states else "")
                             + ") and of the mean-speed error (m/s)",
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
