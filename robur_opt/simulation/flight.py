"""Fixed-step RK4 flight simulator, vectorised over a population and compiled to C.

State of one individual (11)::

    x, z, pitch, xdot, zdot, pitchdot,         body (world x forward, z up; pitch nose up)
    E_abs, E_aero, E_positive,                 joint work integrals of P_abs, P_aero, P_positive [J]
    S_err,                                     integral of (x - V t)^2 + z^2 [m^2 s]
    t                                          time [s]

Start: level flight at the target speed ``V`` (x = z = 0, pitch from the config, xdot = V).  The joints
follow the sinusoidal wingbeat of :mod:`robur_opt.models.wingbeat`; the body answers through
:class:`robur_opt.models.dynamics.FlightModel`.  One compiled CasADi Function advances every individual by a
chunk of steps (``mapaccum`` over steps, ``map`` over individuals, threads over cores); between chunks the
individuals are checked and a diverged one (non-finite state, ``|pitch|`` beyond the limit, height lost
beyond the limit, speed outside its band) is frozen and flagged, never raised.

Objectives (documented in the result):

* ``horizontality_m = sqrt(S_err / duration)``: RMS distance, over the flight, from the ideal level path at
  the target speed (altitude drift and speed drift both grow it; zero for perfectly level flight at V);
* ``specific_power_W_per_kg = E_abs / duration / total_mass``: mean mechanical power per kg.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.codegen import compiled
from robur_opt.models.dynamics import N_BODY, FlightModel
from robur_opt.models.power import power_expressions
from robur_opt.models.vehicle import total_mass
from robur_opt.models.wingbeat import N_GENES, check_genes, joint_motion

N_STATE = 11
STATE_NAMES = ("x", "z", "pitch", "xdot", "zdot", "pitchdot", "E_abs", "E_aero", "E_positive", "S_err", "t")


def state_derivative(model: FlightModel, state: Any, genes: Any, speed: Any) -> Any:
    """Time derivative of the simulator state (CasADi), for one individual."""
    t = state[10]
    q_joint, qd_joint, qdd_joint = joint_motion(t, genes)
    q = ca.vertcat(state[0:3], q_joint)
    qd = ca.vertcat(state[3:6], qd_joint)
    body_acc, tau, tau_aero, _, _ = model.dynamics(q, qd, qdd_joint, genes[0:2])
    p_abs, p_aero, p_positive = power_expressions(tau, tau_aero, qd_joint)
    error = (state[0] - speed * t) ** 2 + state[1] ** 2
    return ca.vertcat(state[3:6], body_acc, p_abs, p_aero, p_positive, error, 1.0)


def initial_state(config: dict[str, Any], speed: float) -> np.ndarray:
    """Level flight at ``speed``: the simulator's initial state."""
    state = np.zeros(N_STATE)
    state[2] = config["flight"]["initial_pitch_rad"]
    state[3] = speed
    return state


@dataclass(frozen=True)
class PopulationResult:
    """Outcome of a population flight (arrays of length P)."""

    horizontality_m: np.ndarray
    specific_power_W_per_kg: np.ndarray
    mean_power_W: np.ndarray
    aero_power_W: np.ndarray
    positive_power_W: np.ndarray
    total_mass_kg: np.ndarray
    diverged: np.ndarray
    divergence_time_s: np.ndarray
    divergence_reason: list[str]
    final_state: np.ndarray = field(repr=False)


class FlightSimulator:
    """RK4 simulator of ten-second flights (duration, step from the config unless given).

    Parameters
    ----------
    model: the flight model.
    time_step_s: RK4 step [s].
    duration_s: flight duration [s].
    chunk_s: interval between divergence checks [s].
    compile_to_c: compile the chunk Function to C (cached); False runs CasADi's virtual machine.
    threads: worker threads of the population map (default: the machine's cores).
    """

    def __init__(
        self,
        model: FlightModel,
        time_step_s: float | None = None,
        duration_s: float | None = None,
        chunk_s: float = 0.25,
        compile_to_c: bool = True,
        threads: int | None = None,
    ) -> None:
        flight = model.config["flight"]
        self.model = model
        self.dt = float(flight["time_step_s"] if time_step_s is None else time_step_s)
        self.duration = float(flight["duration_s"] if duration_s is None else duration_s)
        if not (1e-5 <= self.dt <= 0.01):
            raise ValueError(f"time_step_s={self.dt:g} s must lie in [1e-5, 0.01]")
        if not (self.dt <= self.duration <= 600.0):
            raise ValueError(f"duration_s={self.duration:g} s must lie in [time_step_s, 600]")
        self.n_steps = int(round(self.duration / self.dt))
        self.chunk_steps = max(1, min(self.n_steps, int(round(chunk_s / self.dt))))
        self.compile_to_c = compile_to_c
        self.threads = threads or os.cpu_count() or 1
        self._step = self._build_step()

    def _build_step(self) -> ca.Function:
        state, genes, speed = ca.SX.sym("state", N_STATE), ca.SX.sym("genes", N_GENES), ca.SX.sym("speed")
        rhs = ca.Function("flight_rhs", [state, genes, speed], [state_derivative(self.model, state, genes, speed)])
        s, g, v = ca.MX.sym("state", N_STATE), ca.MX.sym("genes", N_GENES), ca.MX.sym("speed")
        h = self.dt
        k1 = rhs(s, g, v)
        k2 = rhs(s + h / 2 * k1, g, v)
        k3 = rhs(s + h / 2 * k2, g, v)
        k4 = rhs(s + h * k3, g, v)
        return ca.Function("flight_rk4_step", [s, g, v], [s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])

    @functools.lru_cache(maxsize=8)
    def _chunk(self, steps: int) -> ca.Function:
        """One individual, ``steps`` RK4 steps; outputs every intermediate state (N_STATE x steps)."""
        function = self._step.mapaccum(f"flight_chunk_{steps}", steps)
        state, genes, speed = ca.MX.sym("state", N_STATE), ca.MX.sym("genes", N_GENES), ca.MX.sym("speed")
        wrapped = ca.Function(f"flight_chunk_dt{self.dt:.2e}_{steps}".replace(".", "p").replace("-", "m").replace("+", ""),
                              [state, genes, speed], [function(state, ca.repmat(genes, 1, steps), ca.repmat(speed, 1, steps))])
        return compiled(wrapped) if self.compile_to_c else wrapped

    @functools.lru_cache(maxsize=16)
    def _population_chunk(self, steps: int, population: int) -> ca.Function:
        chunk = self._chunk(steps)
        if population == 1:
            return chunk
        return chunk.map(population, "thread", min(self.threads, population))

    def _check(self, states: np.ndarray, speed: float) -> list[str]:
        """Divergence reason per individual ('' when fine), from the last state of a chunk (N_STATE x P)."""
        flight = self.model.config["flight"]
        low, high = flight["divergence_speed_band"]
        reasons = []
        for column in states.T:
            if not np.all(np.isfinite(column)):
                reasons.append("non-finite state")
            elif abs(column[2]) > flight["divergence_max_pitch_rad"]:
                reasons.append(f"attitude lost: |pitch| > {math.degrees(flight['divergence_max_pitch_rad']):.0f} deg")
            elif column[1] < -flight["divergence_max_altitude_loss_m"]:
                reasons.append(f"crashed: lost more than {flight['divergence_max_altitude_loss_m']:g} m of height")
            elif not (low * speed <= math.hypot(column[3], column[4]) <= high * speed):
                reasons.append(f"speed outside [{low:g}, {high:g}] x target")
            else:
                reasons.append("")
        return reasons

    def run(
        self, genes: np.ndarray, speed: float, record: bool = False, initial: np.ndarray | None = None
    ) -> tuple[PopulationResult, np.ndarray | None]:
        """Fly a population ``genes`` (P x 12) at target ``speed`` [m/s]; with ``record`` also return every
        state (steps+1 x N_STATE x P).  ``initial`` (N_STATE, or N_STATE x P) replaces the level-flight start."""
        genes = np.atleast_2d(np.asarray(genes, dtype=float))
        if genes.shape[1] != N_GENES:
            raise ValueError(f"genes must have {N_GENES} columns, got shape {genes.shape}")
        if not (0.5 <= speed <= 40.0):
            raise ValueError(f"speed={speed!r} m/s must lie in [0.5, 40]")
        for row in genes:
            check_genes(row, self.model.config)
        population = genes.shape[0]
        start = initial_state(self.model.config, speed) if initial is None else np.asarray(initial, dtype=float)
        states = np.array(np.broadcast_to(start.reshape(N_STATE, -1), (N_STATE, population)))
        history = [states.copy()] if record else None
        diverged = np.zeros(population, dtype=bool)
        divergence_time = np.full(population, np.nan)
        reasons = [""] * population
        done = 0
        while done < self.n_steps:
            steps = min(self.chunk_steps, self.n_steps - done)
            function = self._population_chunk(steps, population)
            out = np.asarray(function(states, genes.T, speed * np.ones((1, population)) if population > 1 else speed))
            out = out.reshape(N_STATE, population, steps) if population > 1 else out.reshape(N_STATE, 1, steps)
            last = out[:, :, -1]
            new_reasons = self._check(last, speed)
            for i, reason in enumerate(new_reasons):
                if reason and not diverged[i]:
                    diverged[i] = True
                    reasons[i] = reason
                    divergence_time[i] = states[10, i] + steps * self.dt
            keep = ~diverged
            states[:, keep] = last[:, keep]
            if record:
                history.extend(np.transpose(out, (2, 0, 1)))
            done += steps
        return self._summarise(genes, states, diverged, divergence_time, reasons), (
            np.stack(history) if record else None
        )

    def _summarise(self, genes: np.ndarray, states: np.ndarray, diverged: np.ndarray, divergence_time: np.ndarray,
                   reasons: list[str]) -> PopulationResult:
        elapsed = np.where(states[10] > 0, states[10], np.nan)
        masses = np.array([float(total_mass(self.model.config, g[0])) for g in genes])
        mean_power = states[6] / elapsed
        nan_if_diverged = lambda v: np.where(diverged, np.nan, v)  # noqa: E731
        return PopulationResult(
            horizontality_m=nan_if_diverged(np.sqrt(states[9] / elapsed)),
            specific_power_W_per_kg=nan_if_diverged(mean_power / masses),
            mean_power_W=nan_if_diverged(mean_power),
            aero_power_W=nan_if_diverged(states[7] / elapsed),
            positive_power_W=nan_if_diverged(states[8] / elapsed),
            total_mass_kg=masses,
            diverged=diverged,
            divergence_time_s=divergence_time,
            divergence_reason=reasons,
            final_state=states,
        )
