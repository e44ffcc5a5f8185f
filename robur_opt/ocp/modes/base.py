"""What every mode of the periodic OCP declares, and the context they share.

A mode is one small object handed to :class:`robur_opt.ocp.periodic_flight.PeriodicFlightOCP` (as a model
object is handed to one solver in acados): it names its states and point variables (:class:`Layout`), gives
their bounds, scales and guess from the seed, its further global variables, the SX model of one collocation
point, what periodicity means for it and which boundary conditions fix it; and, given decoded values
(:class:`robur_opt.ocp.beat.CollocatedBeat`), the flight model's coordinates and the power its objective
counts.  The OCP assembles the rest (period, morphology, pitch, transcription, periodicity, means, objective)
for any of them.  A mode fills in the abstract declarations and may override the defaults; the shared
context (the seed's motion and scales, the free body's bounds) lives here.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from robur_opt.models.dynamics import N_BODY, FlightModel, body_reaction_scale
from robur_opt.models.power import power_series
from robur_opt.models.wingbeat import gene_bounds, sample_joint_motion, stroke_top_time
from robur_opt.ocp.beat import CollocatedBeat
from robur_opt.ocp.collocation import PointModel
from robur_opt.ocp.flight_settings import FlightOCPSettings, Seed
from robur_opt.ocp.layout import Layout
from robur_opt.ocp.objectives import objective_named
from robur_opt.ocp.structured_nlp import TranscribedProblem
from robur_opt.simulation.aero_states import equilibrium_states

JOINT_RANGE_KEYS = ("dihedral_range_rad", "shoulder_incidence_range_rad", "wrist_sweep_range_rad",
                    "wrist_incidence_range_rad")
AERO_STATE_SCALE = 0.5   # m^2/s: a strip's circulation V c Cl / 2 at 10 m/s, c = 0.1 m, Cl = 1
POWER_SCALE_W = 5.0   # the scale of every power split and of the power integrand
PARAMETERS = Layout([("T", 1), ("morphology", 2), ("pitch", 1)])
"""The global variables every mode has, first in the parameter vector; a mode's own follow them."""

GlobalVariable = tuple[Any, Any, np.ndarray, Any]
"""``(lower, upper, guess, scale)`` of a global decision variable."""


@dataclass(frozen=True)
class Rows:
    """Named constraint rows stacked: one expression, its bounds and scales, and which rows each name holds."""

    expression: Any
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray
    layout: Layout


def stack_rows(rows: dict[str, tuple[Any, Any, Any, Any]]) -> Rows:
    """Named rows ``name -> (expression, lower, upper, scale)`` (bounds and scales scalars or vectors) stacked
    in the order given."""
    pieces = list(rows.values())
    lower, upper, scale = (np.concatenate([np.broadcast_to(np.asarray(p[i], float), (p[0].shape[0],)) for p in pieces])
                           for i in (1, 2, 3))
    return Rows(ca.vertcat(*[p[0] for p in pieces]), lower, upper, scale,
                Layout([(name, p[0].shape[0]) for name, p in rows.items()]))


def select_blocks(info: dict[str, np.ndarray], layout: Layout, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The named blocks (in the order given) of every vector in ``info`` (bounds and scales laid out by
    ``layout``): one mode's variables as a subset of another's."""
    rows = layout.indices(*names)
    return {key: value[rows] for key, value in info.items()}


def assemble_info(layout: Layout, blocks: dict[str, dict[str, Any]]) -> dict[str, np.ndarray]:
    """``lower``, ``upper`` and ``scale`` vectors in ``layout``'s order from each block's own (``blocks``:
    block name -> {lower, upper, scale}, scalars filling their block)."""
    return {key: layout.assemble(**{name: blocks[name][key] for name in layout.names})
            for key in ("lower", "upper", "scale")}


def point_model_of(function: ca.Function, path: Rows, check: ca.Function | None = None,
                   checked: Rows | None = None, constants: np.ndarray | None = None) -> PointModel:
    """The :class:`PointModel` of a point Function with its named path rows (and between-point checks) and
    the values of its ``K`` input (``constants``: the model's named parameters)."""
    constants = np.zeros(0) if constants is None else np.asarray(constants, float)
    if check is None or checked is None:
        return PointModel(function, path.lower, path.upper, path.scale, path_rows=path.layout, constants=constants)
    return PointModel(function, path.lower, path.upper, path.scale, check, checked.lower, checked.upper, checked.scale,
                      path_rows=path.layout, check_rows=checked.layout, constants=constants)


class FlightMode(ABC):
    """One kind of periodic wingbeat problem (see the module docstring).  Class attributes:

    ``record_mode`` (``solution.json``'s ``mode``), ``objective_description``, ``compiles_on_first_use``
    (whether ``compile="auto"`` compiles its full library on a cache miss, in the background: ``background``;
    else ``programs``, its lane programs only),
    ``joints_are_states`` (the joint angles are collocated states, not derived), ``body_is_free`` (the body
    moves: verification re-simulates it; else the wind tunnel's cycle means are checked), ``n_integrands``,
    ``mumps_compressed_ordering`` (whether MUMPS orders the KKT systems on the compressed graph of 2x2
    pivots, :mod:`robur_opt.runtime.mumps_ordering`, or by METIS with IPOPT's controls), ``cold_start_mu_strategy``
    (IPOPT's barrier strategy from a seed, where the settings leave it to the problem)."""

    record_mode = "free_flight"
    mode_name: str = ""   # its name in the registry (robur_opt.ocp.modes.registry), set by register_mode
    mumps_compressed_ordering = True
    """Order MUMPS's compressed graph (:mod:`robur_opt.runtime.mumps_ordering`): the faster for free flight,
    the same iterates (docs/measurements.md); the mechanism keeps METIS."""
    cold_start_mu_strategy = "adaptive"
    objective_description = ("mean of 2 sum_j |tau_j qdot_j| (both wings), split p+ - p- = tau qdot; "
                             "plus rho mean(sum qddot^2) reported as regularisation_W")
    compiles_on_first_use = True
    joints_are_states = True
    body_is_free = True
    n_integrands = 2
    objective_quantities: tuple[str, ...] = ()   # what an objective may ask of the point model (current, ...)
    states: Layout
    points: Layout

    def __init__(self, model: FlightModel, settings: FlightOCPSettings, seed: Seed) -> None:
        self.model, self.settings, self.seed = model, settings, seed
        self.config = model.config
        ocp = self.config["ocp"]
        f_low, f_high = ocp["frequency_range_Hz"]
        self.period_bounds = (1.0 / f_high, 1.0 / f_low)
        self.joint_ranges = np.array([ocp[k] for k in JOINT_RANGE_KEYS], dtype=float)
        if not settings.folding:
            self.joint_ranges[2] = [0.0, 0.0]
        self.gene_lower, self.gene_upper = gene_bounds(self.config)
        self.rho = ocp["acceleration_regularisation_W_s4"]
        self.objective = objective_named(settings.objective)
        self.objective.check(self)
        if model.n_aero_states:   # the aerodynamic model's states, last: periodic like the others
            self.states = Layout([*((name, self.states[name].stop - self.states[name].start)
                                    for name in self.states.names), ("aero", model.n_aero_states)])

    # -- the aerodynamic model's states (none for the quasi-steady strips) ---------------------------
    def aero_state_info(self) -> dict[str, dict[str, Any]]:
        """Bounds and scale of the ``aero`` block, where the model has states."""
        if not self.model.n_aero_states:
            return {}
        return {"aero": {"lower": -np.inf, "upper": np.inf, "scale": AERO_STATE_SCALE}}

    def aero_state_guess(self, Q: np.ndarray, Qd: np.ndarray) -> dict[str, np.ndarray]:
        """The ``aero`` block's guess: where the states rest in the flow of the guess's motion (n x 7 each)."""
        if not self.model.n_aero_states:
            return {}
        return {"aero": equilibrium_states(self.model, Q.T, Qd.T, self.seed.genes[0:2]).T}

    def aero_symbols(self, x: Any) -> Any:
        """The ``aero`` block of a state symbol (empty where the model has no states)."""
        return x[self.states["aero"]] if "aero" in self.states else ca.SX(0, 1)

    def aero_states(self, beat: CollocatedBeat, s: np.ndarray) -> np.ndarray:
        """The aerodynamic model's states of a solved beat at normalised times ``s`` (n x states)."""
        if "aero" not in self.states:
            return np.zeros((len(s), 0))
        return beat.states(s)[:, self.states["aero"]]

    # -- shared context ----------------------------------------------------------------------------
    @property
    def omega(self) -> float:
        """The seed's angular flapping frequency [rad/s]: the scale of rates and accelerations."""
        return 2.0 * math.pi * self.seed.genes[2]

    @property
    def weight_N(self) -> float:
        return self.model.weight_N(self.seed.genes[0])

    @property
    def reaction_scale(self) -> np.ndarray:
        return body_reaction_scale(self.weight_N)

    def sizes(self) -> tuple[int, int, int]:
        """Numbers of states, point variables and integrands."""
        return self.states.size, self.points.size, self.n_integrands + self.objective.n_integrands(self)

    def seed_motion(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Seed joint motion (n x 4 each) at normalised times, shifted so that s = 0 is the top of the stroke."""
        genes = self.seed.genes
        period = 1.0 / genes[2]
        q, qd, qdd = sample_joint_motion(np.asarray(s) * period + stroke_top_time(period), genes)
        if not self.settings.folding:
            q[2], qd[2], qdd[2] = 0.0, 0.0, 0.0
        q = np.clip(q.T, self.joint_ranges[:, 0], self.joint_ranges[:, 1])
        return q, qd.T, qdd.T

    def seed_coordinates(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The seed in straight flight at the target speed: Q, Qdot, Qddot (n x 7) at normalised times."""
        q, qd, qdd = self.seed_motion(s)
        v, period, n = self.settings.speed_m_s, 1.0 / self.seed.genes[2], len(s)
        Q = np.column_stack([v * period * s, np.zeros(n), np.full(n, self.seed.pitch_rad), q])
        Qd = np.column_stack([np.full(n, v), np.zeros((n, 2)), qd])
        return Q, Qd, np.column_stack([np.zeros((n, N_BODY)), qdd])

    def seed_power_split(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The seed's joint power split ``(p+, p-)`` (n x 4 each, one wing) at the seed's pitch, with the body
        at the origin (the torques do not depend on where it is)."""
        Q, Qd, Qdd = self.seed_coordinates(s)
        Q[:, 0] = 0.0
        aero = self.aero_state_guess(Q, Qd).get("aero", np.zeros((len(s), 0)))
        tau = self.model.inverse_dynamics.map(len(s))(Q=Q.T, Qdot=Qd.T, Qddot=Qdd.T, morphology=self.seed.genes[0:2],
                                                       parameters=self.model.parameter_values,
                                                       aero_state=aero.T)["joint_torque"]
        power = np.asarray(tau).T * Qd[:, N_BODY:]
        return np.maximum(power, 0.0), np.maximum(-power, 0.0)

    def body_state_info(self) -> dict[str, dict[str, np.ndarray]]:
        """Bounds and scales of the free body's states: ``body`` (x, z, pitch) and ``body_rates``."""
        ocp, v = self.config["ocp"], self.settings.speed_m_s
        pitch = ocp["pitch_range_rad"]
        return {"body": {"lower": [-np.inf, -np.inf, pitch[0]], "upper": [np.inf, np.inf, pitch[1]],
                         "scale": [v / self.seed.genes[2], 0.1, 0.1]},
                "body_rates": {"lower": [0.0, -np.inf, -np.inf], "upper": [4.0 * v, np.inf, np.inf],
                               "scale": [v, 1.0, 1.0]}}

    # -- what a mode declares (defaults) -------------------------------------------------------------
    @abstractmethod
    def state_info(self) -> dict[str, np.ndarray]:
        """``lower``, ``upper``, ``scale`` of the states (vectors in :attr:`states` order)."""

    @abstractmethod
    def point_info(self) -> dict[str, np.ndarray]:
        """``lower``, ``upper``, ``scale`` of the point variables (vectors in :attr:`points` order)."""

    @abstractmethod
    def state_guess(self, s: np.ndarray) -> np.ndarray:
        """The states' guess (n x nx) at normalised times ``s``, from the seed (or the mode's reference)."""

    @abstractmethod
    def point_guess(self, s: np.ndarray) -> np.ndarray:
        """The point variables' guess (n x nu) at normalised times ``s``."""

    def pitch_bounds(self) -> tuple[float, float]:
        """Bounds of the global ``pitch`` (the held body's pitch; fixed at the setting's, or 0, where the body
        pitch is a state)."""
        pitch = self.settings.pitch_rad if self.settings.pitch_rad is not None else 0.0
        return pitch, pitch

    def parameters(self) -> dict[str, GlobalVariable]:
        """The mode's own global variables, after :data:`PARAMETERS` in the parameter vector, in order."""
        return {}

    @property
    def constants(self) -> np.ndarray:
        """The values of the point Functions' ``K`` input: the flight model's named parameters
        (:attr:`robur_opt.models.dynamics.FlightModel.parameters`), numbers of the config, not decision
        variables; one compiled library serves every vehicle."""
        return self.model.parameter_values

    def constant_symbols(self) -> ca.SX:
        """A fresh ``K`` symbol for a point Function's constants input (:attr:`constants`)."""
        return ca.SX.sym("K", len(self.constants))

    @abstractmethod
    def point_model(self, parameters: Layout) -> PointModel:
        """The SX model of one collocation point (dynamics, path constraints, integrands) for a parameter
        vector laid out as ``parameters``."""

    def held_controls(self) -> np.ndarray | None:
        """Point variables held constant over each interval (the joint accelerations), or None."""
        return None

    def integral_scale(self) -> np.ndarray:
        return np.array([POWER_SCALE_W, 0.1] + [POWER_SCALE_W] * self.objective.n_integrands(self))

    def global_variables(self) -> dict[str, GlobalVariable]:
        """The mode's own global variables (:meth:`parameters`), then its objective's."""
        return {**self.parameters(), **self.objective.global_variables(self)}

    @property
    def objective_text(self) -> str:
        """What the problem minimises, in words (``solution.json``'s ``objective``)."""
        return self.objective.description(self)

    def periodic_shift(self, period: Any) -> Any:
        """``X(T) - X(0)`` required: ``V T`` on the forward position where the body is free, else zero."""
        if self.body_is_free:
            return ca.vertcat(self.settings.speed_m_s * period, ca.SX.zeros(self.states.size - 1))
        return ca.SX.zeros(self.states.size)

    def boundary_constraints(self, problem: TranscribedProblem, X0: Any, means: Any, scale: np.ndarray) -> None:
        """The phase and the mode's other conditions on the start state and the cycle means."""

    def pin_start_position(self, problem: TranscribedProblem, X0: Any) -> None:
        """x and z: nothing depends on where the beat starts (uniform air), so both are pinned; a free height
        leaves the KKT system a null direction along which IPOPT's steps can reach 1e14."""
        body = self.states["body"]
        problem.constrain("start position", X0[body.start:body.start + 2], 0.0, 0.0, 1.0)

    def decoded_design(self, values: dict[str, np.ndarray], morphology: np.ndarray, period_s: float
                       ) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
        """The design values a solution carries (by name) and its 12 sinusoid genes (None: not sinusoidal)."""
        return values, None

    @abstractmethod
    def coordinates(self, beat: CollocatedBeat, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Q, Qdot, Qddot (n x 7, the flight model's coordinates) of ``beat`` at normalised times ``s``."""

    def instantaneous_power(self, beat: CollocatedBeat, s: np.ndarray, Qd: np.ndarray, tau: np.ndarray,
                            tau_aero: np.ndarray) -> np.ndarray:
        """The objective's power [W] at normalised times ``s`` for motion rates ``Qd`` (n x 7) and one-wing
        joint torques ``tau`` (n x 4): here ``2 sum_j |tau_j qdot_j|``."""
        return power_series(tau, tau_aero, Qd[:, N_BODY:])["abs"]

    def extra_series(self, beat: CollocatedBeat, s: np.ndarray, tau: np.ndarray) -> dict[str, np.ndarray]:
        """Further dense series of a mode (none here)."""
        return {}

    def verification_extras(self, beat: CollocatedBeat, dense: dict[str, np.ndarray], s: np.ndarray, Qd: np.ndarray,
                            tau: np.ndarray) -> dict[str, Any]:
        """Further checks of a mode on the re-simulated motion (none here); a ``checks_passed`` entry, when
        present, must be true for the solution to pass."""
        return {}

    def extra_record(self, beat: CollocatedBeat, dense: dict[str, np.ndarray], specific_power_W_per_kg: float
                     ) -> dict[str, Any]:
        """Further ``solution.json`` entries of a mode (none here)."""
        return {}

    def compile_policy(self, requested: str) -> str:
        """The compile policy a solve of this mode uses for ``requested`` (``auto`` resolved)."""
        if requested != "auto":
            return requested
        return "background" if self.compiles_on_first_use else "programs"
