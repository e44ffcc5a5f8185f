"""Fixed-step RK4 flight simulator, vectorised over a population and compiled to C.

State of one individual (11)::

    x, z, pitch, xdot, zdot, pitchdot,         body (world x forward, z up; pitch nose up)
    E_abs, E_aero, E_positive,                 joint work integrals of P_abs, P_aero, P_positive [J]
    S_err,                                     integral of (x - V t)^2 + z^2 [m^2 s]
    t                                          time [s]
    (the aerodynamic model's states, if any)   model.aero_state_names, from their equilibrium at the start

Start: level flight at the target speed ``V`` (x = z = 0, pitch from the config, xdot = V).  The joints
follow the sinusoidal wingbeat of :mod:`robur_opt.models.wingbeat`; the body answers through
:class:`robur_opt.models.dynamics.FlightModel`.  One compiled CasADi Function advances every individual by a
chunk of steps (``mapaccum`` over steps, ``map`` over individuals, threads over cores); between chunks the
individuals are checked and a diverged one (non-finite state, ``|pitch|`` beyond the limit, height lost
beyond the limit, speed outside its band) is frozen and flagged, never raised.

Objectives (documented in the result):

* ``horizontality_m = sqrt(S_err / duration)``: RMS distance, over the flight, from the ideal level path at
  the target speed (altitude drift and speed drift both grow it; zero for perfectly level flight at V);
* ``specific_power_W_per_kg = E_abs / duration / total_mass``: mean mechanical power per kg;
* ``energy_corrected_specific_power_W_per_kg = (E_abs - (E_end - E_start)) / duration / total_mass``: the
  same, less the rate at which the vehicle's mechanical energy grew (kinetic + potential of body, tail and
  both wings, from the flight model's exact ``energy``), so a flight that descends or slows pays for the
  energy it borrowed and a glide costs its weight times its sink rate.  It is the GA's power objective:
  comparable with the periodic OCP's strictly level power, where the energy change over a period is zero.
"""

from __future__ import annotations

import functools
import logging
import math
import os
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.runtime import UnsupportedOperation, VectorisedChunk, compilation_enabled, compiled, population_map
from robur_opt.config_schema import SIMULATION_SPEED_RANGE_M_S
from robur_opt.errors import UserInputError
from robur_opt.models.dynamics import FlightModel
from robur_opt.models.power import power_expressions
from robur_opt.models.vehicle import total_mass
from robur_opt.models.wingbeat import N_GENES, check_genes, joint_motion, sample_joint_motion
from robur_opt.simulation.aero_states import equilibrium_states

LOG = logging.getLogger(__name__)
N_STATE = 11
STATE_NAMES = ("x", "z", "pitch", "xdot", "zdot", "pitchdot", "E_abs", "E_aero", "E_positive", "S_err", "t")


def state_size(model: FlightModel) -> int:
    """The simulator state's length: :data:`N_STATE`, then the aerodynamic model's states."""
    return N_STATE + model.n_aero_states


def state_derivative(model: FlightModel, state: Any, genes: Any, speed: Any) -> Any:
    """Time derivative of the simulator state (CasADi), for one individual."""
    t = state[10]
    q_joint, qd_joint, qdd_joint = joint_motion(t, genes)
    q = ca.vertcat(state[0:3], q_joint)
    qd = ca.vertcat(state[3:6], qd_joint)
    out = model.dynamics(Q=q, Qdot=qd, joint_acceleration=qdd_joint, morphology=genes[0:2],
                         parameters=model.parameter_values, aero_state=state[N_STATE:])
    body_acc, tau, tau_aero = out["body_acceleration"], out["joint_torque"], out["aero_joint_torque"]
    p_abs, p_aero, p_positive = power_expressions(tau, tau_aero, qd_joint)
    error = (state[0] - speed * t) ** 2 + state[1] ** 2
    return ca.vertcat(state[3:6], body_acc, p_abs, p_aero, p_positive, error, 1.0, out["aero_state_rate"])


def initial_state(config: dict[str, Any], speed: float) -> np.ndarray:
    """Level flight at ``speed``: the simulator's initial state (without the aerodynamic states)."""
    state = np.zeros(N_STATE)
    state[2] = config["flight"]["initial_pitch_rad"]
    state[3] = speed
    return state


def with_aero_equilibrium(model: FlightModel, states: np.ndarray, genes: np.ndarray) -> np.ndarray:
    """Simulator states (``N_STATE x P``, or already with the aerodynamic rows) completed with the
    aerodynamic model's states at their equilibrium in each individual's flow at its state's time."""
    if not model.n_aero_states:
        return states[:N_STATE]
    Q, Qd = np.zeros((7, states.shape[1])), np.zeros((7, states.shape[1]))
    for i, (state, row) in enumerate(zip(states.T, genes)):
        q_joint, qd_joint, _ = sample_joint_motion(np.array([state[10]]), row)
        Q[:, i], Qd[:, i] = np.concatenate([state[0:3], q_joint[:, 0]]), np.concatenate([state[3:6], qd_joint[:, 0]])
    return np.vstack([states[:N_STATE], equilibrium_states(model, Q, Qd, genes[:, 0:2].T)])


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
    energy_change_J: np.ndarray = field(repr=False)
    energy_corrected_specific_power_W_per_kg: np.ndarray = field(repr=False)


class FlightSimulator:
    """RK4 simulator of flights of ``duration_s`` (from the config unless given).

    Each individual takes its own step ``dt = min(max_time_step_s, 1 / (f steps_per_wingbeat))``, rounded
    down so that a whole number of chunks of ``chunk_steps`` steps ends exactly at the duration: fast
    wingbeats get fine steps, slow ones coarse steps.  Only the individuals still flying are computed in
    each chunk.

    Parameters
    ----------
    model: the flight model.
    max_time_step_s: largest RK4 step [s].
    steps_per_wingbeat: RK4 steps per flapping period at least.
    duration_s: flight duration [s].
    chunk_steps: steps between divergence checks.
    compile_to_c: compile the chunk Function to C (cached); False runs CasADi's virtual machine.
    threads: worker threads of the population map (default: the machine's cores).
    vectorised: with ``compile_to_c``, run the chunk of :mod:`robur_opt.runtime.vectorised` (several
        individuals per SIMD instruction, libmvec's transcendentals: the same flights to about 1e-12, several
        times faster per thread, see benchmarks/simulator_speed.py); False, or no working compiler, runs
        CasADi's mapped chunk.
    """

    def __init__(
        self,
        model: FlightModel,
        max_time_step_s: float | None = None,
        steps_per_wingbeat: int | None = None,
        duration_s: float | None = None,
        chunk_steps: int = 100,
        compile_to_c: bool = True,
        threads: int | None = None,
        vectorised: bool = True,
    ) -> None:
        flight = model.config["flight"]
        self.model = model
        self.max_dt = float(flight["max_time_step_s"] if max_time_step_s is None else max_time_step_s)
        self.steps_per_wingbeat = int(flight["steps_per_wingbeat"] if steps_per_wingbeat is None else steps_per_wingbeat)
        self.duration = float(flight["duration_s"] if duration_s is None else duration_s)
        if not (1e-5 <= self.max_dt <= 0.01):
            raise UserInputError(f"max_time_step_s={self.max_dt:g} s must lie in [1e-5, 0.01]")
        if not (10 <= self.steps_per_wingbeat <= 10000):
            raise UserInputError(f"steps_per_wingbeat={self.steps_per_wingbeat} must lie in [10, 10000]")
        if not (0.01 <= self.duration <= 600.0):
            raise UserInputError(f"duration_s={self.duration:g} s must lie in [0.01, 600]")
        if not (1 <= chunk_steps <= 100000):
            raise UserInputError(f"chunk_steps={chunk_steps} must lie in [1, 100000]")
        self.chunk_steps = int(chunk_steps)
        self.compile_to_c = compile_to_c
        self.threads = threads or os.cpu_count() or 1
        self.vectorised = vectorised and compile_to_c
        self._step = self._build_step()

    def time_steps(self, frequency_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step [s] and number of chunks of each individual."""
        target = np.minimum(self.max_dt, 1.0 / (np.asarray(frequency_hz, float) * self.steps_per_wingbeat))
        chunks = np.maximum(1, np.ceil(self.duration / (target * self.chunk_steps)).astype(int))
        return self.duration / (chunks * self.chunk_steps), chunks

    def _build_step(self) -> ca.Function:
        self.n_state = n_state = state_size(self.model)
        state, genes, speed = ca.SX.sym("state", n_state), ca.SX.sym("genes", N_GENES), ca.SX.sym("speed")
        rhs = ca.Function("flight_rhs", [state, genes, speed], ca.cse([state_derivative(self.model, state, genes, speed)]))
        self._rhs = rhs
        s, g, v, h = ca.MX.sym("state", n_state), ca.MX.sym("genes", N_GENES), ca.MX.sym("speed"), ca.MX.sym("dt")
        k1 = rhs(s, g, v)
        k2 = rhs(s + h / 2 * k1, g, v)
        k3 = rhs(s + h / 2 * k2, g, v)
        k4 = rhs(s + h * k3, g, v)
        return ca.Function("flight_rk4_step", [s, g, v, h], [s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])

    @functools.cached_property
    def _chunk(self) -> ca.Function:
        """One individual, ``chunk_steps`` RK4 steps; outputs every intermediate state (N_STATE x steps)."""
        steps = self.chunk_steps
        function = self._step.mapaccum("flight_steps", steps)
        state, genes = ca.MX.sym("state", self.n_state), ca.MX.sym("genes", N_GENES)
        speed, dt = ca.MX.sym("speed"), ca.MX.sym("dt")
        wrapped = ca.Function(
            f"flight_chunk_{steps}", [state, genes, speed, dt],
            [function(state, ca.repmat(genes, 1, steps), ca.repmat(speed, 1, steps), ca.repmat(dt, 1, steps))],
        )
        return compiled(wrapped) if self.compile_to_c else wrapped

    @functools.cached_property
    def _vector_chunk(self) -> VectorisedChunk | None:
        """The vectorised chunk, or None (CasADi's mapped chunk runs) when it is off or cannot be built."""
        if not self.vectorised or not compilation_enabled():
            return None
        try:
            return VectorisedChunk(self._rhs, self.n_state, N_GENES, self.chunk_steps, self.threads)
        except (UnsupportedOperation, OSError) as error:
            LOG.warning("vectorised simulator unavailable (%s): running CasADi's mapped chunk", error)
            return None

    def _advance(self, states: np.ndarray, genes: np.ndarray, speed: float, dt: np.ndarray, record: bool
                 ) -> tuple[np.ndarray, np.ndarray | None]:
        """One chunk of the individuals given (columns): their last states and, with ``record``, every
        state of the chunk (N_STATE x n x chunk_steps)."""
        n = states.shape[1]
        vector = self._vector_chunk
        if vector is not None:
            return vector(states, genes.T, np.full(n, float(speed)), dt, record)
        out = np.asarray(self._population_chunk(n)(states, genes.T, speed * np.ones((1, n)), dt[None, :]))
        out = out.reshape(self.n_state, n, self.chunk_steps)
        return out[:, :, -1], out

    @functools.lru_cache(maxsize=64)
    def _population_chunk(self, population: int) -> ca.Function:
        if population == 1:
            return self._chunk
        return self._chunk.map(population, population_map(), min(self.threads, population))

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
    ) -> tuple[PopulationResult, list[np.ndarray] | None]:
        """Fly a population ``genes`` (P x 12) at target ``speed`` [m/s].

        With ``record``, also returns each individual's every state (a list of steps+1 x N_STATE arrays,
        cut at divergence).  ``initial`` (N_STATE, or N_STATE x P) replaces the level-flight start.
        """
        genes = np.atleast_2d(np.asarray(genes, dtype=float))
        if genes.shape[1] != N_GENES:
            raise UserInputError(f"genes must have {N_GENES} columns, got shape {genes.shape}")
        low, high = SIMULATION_SPEED_RANGE_M_S
        if not (low <= speed <= high):
            raise UserInputError(f"speed={speed!r} m/s must lie in [{low:g}, {high:g}]")
        for row in genes:
            check_genes(row, self.model.config)
        population = genes.shape[0]
        start = initial_state(self.model.config, speed) if initial is None else np.asarray(initial, dtype=float)
        rows = start.shape[0]
        if rows not in (N_STATE, self.n_state):
            raise UserInputError(f"initial has {rows} rows; a simulator state has {N_STATE} (or {self.n_state} with "
                                 "the aerodynamic states)")
        states = np.array(np.broadcast_to(start.reshape(rows, -1), (rows, population)))
        if rows == N_STATE:   # the aerodynamic states, where the model has any, start at their equilibrium
            states = with_aero_equilibrium(self.model, states, genes)
        start_states = states.copy()
        dt, chunks = self.time_steps(genes[:, 2])
        history = [[states[:, i].copy()[None, :]] for i in range(population)] if record else None
        diverged = np.zeros(population, dtype=bool)
        divergence_time = np.full(population, np.nan)
        reasons = [""] * population
        done = np.zeros(population, dtype=int)
        while True:
            active = np.flatnonzero((done < chunks) & ~diverged)
            if active.size == 0:
                break
            last, out = self._advance(states[:, active], genes[active], speed, dt[active], record)
            for k, (i, reason) in enumerate(zip(active, self._check(last, speed))):
                if record:
                    history[i].append(out[:, k, :].T)
                if reason:
                    diverged[i] = True
                    reasons[i] = reason
                    divergence_time[i] = states[10, i] + self.chunk_steps * dt[i]
                else:
                    states[:, i] = last[:, k]
            done[active] += 1
        recorded = [np.concatenate(h) for h in history] if record else None
        energy_change = self.mechanical_energy(states, genes) - self.mechanical_energy(start_states, genes)
        return self._summarise(genes, states, diverged, divergence_time, reasons, energy_change), recorded

    def mechanical_energy(self, states: np.ndarray, genes: np.ndarray) -> np.ndarray:
        """Kinetic + potential energy [J] of the whole vehicle (body, tail, both wings) in each simulator
        state (columns of ``states``, N_STATE x P), the joints where the wingbeat ``genes`` (P x 12) puts
        them at the state's time."""
        genes = np.atleast_2d(genes)
        n = genes.shape[0]
        Q, Qd, Qdd = np.zeros((7, n)), np.zeros((7, n)), np.zeros((4, n))
        for i, (state, row) in enumerate(zip(states.T, genes)):
            q_joint, qd_joint, qdd_joint = sample_joint_motion(np.array([state[10]]), row)
            Q[:, i] = np.concatenate([state[0:3], q_joint[:, 0]])
            Qd[:, i] = np.concatenate([state[3:6], qd_joint[:, 0]])
            Qdd[:, i] = qdd_joint[:, 0]
        out = self._energy_map(n)(Q=Q, Qdot=Qd, joint_acceleration=Qdd, morphology=genes[:, 0:2].T,
                                    parameters=self.model.parameter_values, aero_state=states[N_STATE:])
        return np.asarray(out["energy"]).ravel()

    @functools.lru_cache(maxsize=8)
    def _energy_map(self, population: int) -> ca.Function:
        return self.model.dynamics.map(population)

    def _summarise(self, genes: np.ndarray, states: np.ndarray, diverged: np.ndarray, divergence_time: np.ndarray,
                   reasons: list[str], energy_change: np.ndarray) -> PopulationResult:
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
            energy_change_J=nan_if_diverged(energy_change),
            energy_corrected_specific_power_W_per_kg=nan_if_diverged((states[6] - energy_change) / elapsed / masses),
        )
