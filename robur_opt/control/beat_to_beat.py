"""Beat-to-beat control of a periodic answer's body: will it fly with a feedback, and with which gains?

The open-loop analysis (:mod:`robur_opt.ocp.stability`) moves the joints exactly as solved, whatever the
body does.  The pseudo-periodic controller (:mod:`robur_opt.control.pseudo_periodic`) does not change that:
it makes a mechanism's wing angle track a target and never sees the body, so with it the body's multipliers
are the open loop's.  What closes the body's loop here is a wingbeat-to-wingbeat feedback (the event-based
law of flapping-flight control): at the start of each beat the body's deviation from the orbit,
``e = y - y*`` over the feedback states (every state but the position ``x`` along the path, which nothing
needs to hold), sets that beat's joint modulation ``u = -K e`` [rad], each joint's angle raised by
``u_j (1 - cos 2 pi t / T) / 2`` (:func:`robur_opt.ocp.resimulation.beat_bump`: zero angle and rate at both
ends of the beat, so the modulated beats join smoothly; for a mechanism answer it is the target its
pseudo-periodic controller tracks, assumed tracked exactly).

Linearised about the orbit, one beat maps ``e`` to ``(A - B K) e`` with ``A`` the open-loop monodromy (over
the feedback states) and ``B = d y(T) / d u`` (central differences of modulated re-simulated beats); the
closed loop's Floquet multipliers are the eigenvalues of ``A - B K``.  The gains are either a user's or
chosen by the discrete LQR on ``(A, B)`` with Bryson's weights (each state's and joint's acceptable
deviation, :class:`BeatToBeatSettings`), which gives the least cost of deviation and effort and a stable
loop wherever one exists.  The record's ``check`` re-simulates ten beats with the feedback applied from a
disturbance along the slowest closed-loop mode and compares the deviation with the multiplier's prediction.
Assumptions: the feedback states (the aerodynamic model's included, if it has any) are measured at each
beat's start; the modulation is small enough for the linearisation (the check's peak command says).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.ocp.resimulation import BodyResimulation, ResimulationFailed
from robur_opt.ocp.solution import OCPSolution
from robur_opt.ocp.stability import NEUTRAL, STEP, floquet_modes, monodromy, state_names

JOINTS = ("dihedral", "shoulder_incidence", "wrist_sweep", "wrist_incidence")
"""The joints a beat's modulation raises (the flight model's coordinates after the body's)."""
NOT_FED_BACK = ("x",)
CHECK_BEATS = 10
CHECK_DISTURBANCE = 1e-4


def default_state_scales() -> dict[str, float]:
    """Bryson's acceptable deviations of the body's states at a beat's start [m, rad, m/s, rad/s]."""
    return {"z": 0.1, "pitch": 0.05, "xdot": 0.3, "zdot": 0.3, "pitchdot": 0.5}


@dataclass(frozen=True)
class BeatToBeatSettings:
    """Bryson's weights of the LQR that chooses the gains: ``Q = diag(1 / state_scale^2)``,
    ``R = diag(1 / joint_scale_rad^2)``.

    Attributes
    ----------
    state_scales:
        Acceptable deviation of each body state at a beat's start (SI); an aerodynamic state not named gets
        ``aero_state_scale``.
    aero_state_scale:
        Acceptable deviation of each aerodynamic model state (its own units).
    joint_scale_rad:
        Acceptable modulation amplitude of each joint [rad] (0.035 rad = 2 deg).
    """

    state_scales: dict[str, float] = field(default_factory=default_state_scales)
    aero_state_scale: float = 1.0
    joint_scale_rad: float = 0.035

    def __post_init__(self) -> None:
        values = {**{f"state_scales[{k!r}]": v for k, v in self.state_scales.items()},
                  "aero_state_scale": self.aero_state_scale, "joint_scale_rad": self.joint_scale_rad}
        for name, value in values.items():
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise UserInputError(f"BeatToBeatSettings {name}={value!r} must be a positive number")

    def weights(self, feedback: tuple[str, ...], n_inputs: int) -> tuple[np.ndarray, np.ndarray]:
        scales = [self.state_scales.get(name, self.aero_state_scale) for name in feedback]
        return np.diag(1.0 / np.square(scales)), np.eye(n_inputs) / self.joint_scale_rad**2


def input_matrix(body: BodyResimulation, y0: np.ndarray, step: float = STEP) -> np.ndarray:
    """``B = d y(T) / d u`` (states x joints): one beat's end state against its joints' modulation."""
    columns = []
    for j in range(len(JOINTS)):
        plus, minus = np.zeros((1, len(JOINTS))), np.zeros((1, len(JOINTS)))
        plus[0, j], minus[0, j] = step, -step
        columns.append((body.period_map(y0, 1, plus) - body.period_map(y0, 1, minus)) / (2.0 * step))
    return np.array(columns).T


def lqr_gains(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The discrete LQR's ``K`` (``u = -K e``) of ``e+ = A e + B u``, cost ``sum e'Qe + u'Ru``."""
    from scipy.linalg import solve_discrete_are

    P = solve_discrete_are(A, B, Q, R)
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


def beat_to_beat_stability(solution: OCPSolution, gains: np.ndarray | None = None,
                           settings: BeatToBeatSettings | None = None, step: float = STEP,
                           open_loop: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, Any]:
    """The ``closed_loop`` record of a periodic answer (module docstring).

    ``gains``: ``K`` [rad per unit of each feedback state], joints x feedback states (the record's
    ``inputs`` and ``feedback_states`` in that order), or None for the LQR's.  ``open_loop``: the monodromy
    and its start state if already taken (:func:`robur_opt.ocp.stability.monodromy`).  A computation that
    fails is reported as failed (``computed: False``), never as stable."""
    settings = settings or BeatToBeatSettings()
    names = state_names(solution)
    feedback = tuple(name for name in names if name not in NOT_FED_BACK)
    base = {"kind": "closed loop: beat-to-beat joint modulation u = -K (y - y*) at each beat's start",
            "inputs": list(JOINTS), "input_shape": "u (1 - cos 2 pi t/T) / 2 over the beat [rad]",
            "feedback_states": list(feedback), "computed": False}
    if gains is not None:
        gains = np.asarray(gains, float)
        if gains.shape != (len(JOINTS), len(feedback)) or not np.all(np.isfinite(gains)):
            raise UserInputError(f"gains: a finite {len(JOINTS)} x {len(feedback)} matrix (joints {JOINTS} by "
                                 f"states {feedback}) is allowed, not shape {gains.shape}")
    if not solution.mode.body_is_free:
        return {**base, "reason": "the body is held (wind tunnel): there is no free flight to control"}
    body = BodyResimulation(solution)
    try:
        matrix, y0 = open_loop or monodromy(solution, step)
        inputs = input_matrix(body, y0, step)
    except (ResimulationFailed, np.linalg.LinAlgError, ValueError) as error:
        return {**base, "reason": f"the re-simulation failed: {error}"}
    rows = [names.index(name) for name in feedback]
    A, B = matrix[np.ix_(rows, rows)], inputs[rows]
    source = "given"
    if gains is None:
        try:
            gains = lqr_gains(A, B, *settings.weights(feedback, len(JOINTS)))
        except (np.linalg.LinAlgError, ValueError) as error:
            return {**base, "reason": f"no stabilising LQR gains (the joints cannot steer every unstable mode): "
                                      f"{error}"}
        source = ("discrete LQR, Bryson weights: states " + ", ".join(
            f"{n} {settings.state_scales.get(n, settings.aero_state_scale):g}" for n in feedback)
            + f"; joints {settings.joint_scale_rad:g} rad")
    closed = matrix.copy()
    closed[:, rows] -= inputs @ gains
    if not np.all(np.isfinite(closed)):
        return {**base, "reason": "the closed-loop monodromy is not finite"}
    modes, radius, column_error = floquet_modes(closed, names, NOT_FED_BACK)
    record = {**base, "computed": True, "gains_source": source, "gains": gains.tolist(),
              "input_matrix": inputs.tolist(), "multipliers": modes, "spectral_radius": radius,
              "stable": bool(radius < 1.0 - NEUTRAL), "cyclic_column_error": column_error,
              "growth_rate_per_s": float(np.log(radius) / solution.period_s) if radius > 0 else None}
    try:
        record["check"] = resimulated_check(body, y0, closed, gains, rows)
    except ResimulationFailed as error:
        record["check"] = {"computed": False, "reason": f"the re-simulation failed: {error}"}
    return record


def slowest_mode(closed: np.ndarray, rows: list[int]) -> tuple[complex, np.ndarray]:
    """The closed loop's largest multiplier over the feedback states and its eigenvector (all states,
    largest feedback entry 1)."""
    multipliers, vectors = np.linalg.eig(closed[np.ix_(rows, rows)])
    k = int(np.argmax(np.abs(multipliers)))
    mu = multipliers[k]
    full = np.zeros(closed.shape[0], complex)
    full[rows] = vectors[:, k]
    others = [i for i in range(closed.shape[0]) if i not in rows]   # x: it takes what the beats give it
    if others and abs(mu - 1.0) > 1e-9:
        full[others] = closed[np.ix_(others, rows)] @ vectors[:, k] / (mu - 1.0)
    return mu, full / np.max(np.abs(full[rows]))


def closed_loop_beats(body: BodyResimulation, start: np.ndarray, references: np.ndarray, gains: np.ndarray,
                      rows: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Re-simulate one beat per row of ``references`` (the orbit's state at each beat's start), each
    modulated by ``-K (y - y*)`` over the feedback states ``rows`` at its start: the states at the beats'
    starts (beats + 1 x states) and the commands (beats x joints) [rad]."""
    states, commands = [np.asarray(start, float)], []
    for reference in references:
        command = -gains @ (states[-1] - reference)[rows]
        commands.append(command)
        states.append(body.period_map(states[-1], 1, command[None, :]))
    return np.array(states), np.array(commands)


def resimulated_check(body: BodyResimulation, y0: np.ndarray, closed: np.ndarray, gains: np.ndarray,
                      rows: list[int]) -> dict[str, Any]:
    """Ten closed-loop beats from ``y0`` plus a small disturbance along the slowest closed-loop mode, against
    the undisturbed orbit: the measured deviation of the feedback states after the beats over the one
    ``Re(mu^10 v)`` predicts (relative error), and the peak command [rad]."""
    mu, vector = slowest_mode(closed, rows)
    orbit = [np.asarray(y0, float)]
    for _ in range(CHECK_BEATS):
        orbit.append(body.period_map(orbit[-1]))
    # the reference the feedback sees at each beat is the undisturbed orbit's own state there
    states, commands = closed_loop_beats(body, orbit[0] + CHECK_DISTURBANCE * vector.real, np.array(orbit[:-1]),
                                         gains, rows)
    measured = (states[-1] - orbit[-1])[rows]
    predicted = CHECK_DISTURBANCE * (mu**CHECK_BEATS * vector).real[rows]
    scale = max(float(np.max(np.abs(predicted))), 1e-300)
    return {"computed": True, "beats": CHECK_BEATS, "disturbance": CHECK_DISTURBANCE,
            "slowest_multiplier": [float(mu.real), float(mu.imag)],
            "predicted_deviation": predicted.tolist(), "measured_deviation": measured.tolist(),
            "relative_error": float(np.max(np.abs(measured - predicted)) / scale),
            "peak_command_rad": float(np.max(np.abs(commands)))}
