"""The periodic minimum-power wingbeat: one beat of free period T, transcribed by the given collocation.

One problem assembles any mode (:mod:`robur_opt.ocp.modes`: free joints, sinusoidal joints, the wind tunnel,
the mechanism in the loop): the global variables every mode has, then the mode's own; the mode's states and
point variables on the collocation grid; periodicity (``X(T) - X(0)`` as the mode says, e.g. ``V T`` on the
forward position in free flight); the mode's phase and boundary conditions.  Objective: the cycle means of
the mode's first two integrands, its power and ``rho mean(sum_j qddot_j^2)`` (config
``ocp.acceleration_regularisation_W_s4``, reported separately as ``regularisation_W``)::

    problem = PeriodicFlightOCP(model, FlightOCPSettings(10.0), Collocation(25), seed)              # free joints
    problem = PeriodicFlightOCP.of(MechanismDrive(model, settings, seed), Collocation(25))   # motors in the loop

Options (:class:`FlightOCPSettings`): morphology (S, AR) fixed from the seed or free within the genome bounds;
folding off pins the sweep to zero; ``wind_tunnel`` and ``sinusoidal_joints`` choose those modes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robur_opt.models.dynamics import FlightModel
from robur_opt.ocp.collocation import Collocation, GridVariables, transcribe
from robur_opt.ocp.flight_settings import FlightOCPSettings, Seed
from robur_opt.ocp.layout import Layout
from robur_opt.ocp.modes import FlightMode, mode_for
from robur_opt.ocp.modes.base import PARAMETERS
from robur_opt.ocp.structured_nlp import TranscribedProblem

__all__ = ["FlightOCPSettings", "PeriodicFlightOCP", "Seed"]


class PeriodicFlightOCP:
    """Builds the NLP of one periodic wingbeat of ``mode`` (the settings' mode when None)."""

    def __init__(self, model: FlightModel, settings: FlightOCPSettings, transcription: Collocation, seed: Seed,
                 mode: FlightMode | None = None) -> None:
        self.model, self.settings, self.transcription, self.seed = model, settings, transcription, seed
        self.mode = mode if mode is not None else mode_for(model, settings, seed)
        self.config = model.config

    @classmethod
    def of(cls, mode: FlightMode, transcription: Collocation) -> PeriodicFlightOCP:
        """The problem of ``mode`` (with its model, settings and seed) transcribed by ``transcription``."""
        return cls(mode.model, mode.settings, transcription, mode.seed, mode)

    def compile_policy(self, requested: str) -> str:
        """The compile policy a solve of this problem uses for ``requested`` (``auto`` resolved)."""
        return self.mode.compile_policy(requested)

    def parameters(self) -> Layout:
        """The global parameter vector ``P``: period, morphology, pitch, then the mode's own variables and its
        objective's."""
        return Layout([*((name, PARAMETERS[name].stop - PARAMETERS[name].start) for name in PARAMETERS.names),
                       *((name, len(v[2])) for name, v in self.mode.global_variables().items())])

    def build(self) -> tuple[TranscribedProblem, Any]:
        """The transcribed problem and its objective (linear in the decision variables)."""
        mode, settings, seed = self.mode, self.settings, self.seed
        problem = TranscribedProblem()
        period_guess = 1.0 / seed.genes[2]
        period = problem.variable("T", 1, mode.period_bounds[0], mode.period_bounds[1], period_guess, period_guess)
        morph_lower = mode.gene_lower[:2] if settings.free_morphology else seed.genes[:2]
        morph_upper = mode.gene_upper[:2] if settings.free_morphology else seed.genes[:2]
        problem.variable("morphology", 2, morph_lower, morph_upper, seed.genes[:2], seed.genes[:2])
        pitch_lower, pitch_upper = mode.pitch_bounds()
        problem.variable("pitch", 1, pitch_lower, pitch_upper, float(np.clip(seed.pitch_rad, pitch_lower, pitch_upper)),
                         0.1)
        for name, (lower, upper, guess, scale) in mode.global_variables().items():
            problem.variable(name, len(guess), lower, upper, guess, scale)
        parameters = self.parameters()
        point_model = mode.point_model(parameters)
        info = mode.state_info()
        grid = GridVariables(info, mode.point_info(), mode.state_guess, mode.point_guess, mode.integral_scale(),
                             mode.held_controls())
        symbols = transcribe(problem, self.transcription, point_model, parameters.names, grid)
        X0, X_end, means = symbols["X0"][:, 0], symbols["X_end"], symbols["means"]
        problem.constrain("periodicity", X_end - X0 - mode.periodic_shift(period), 0.0, 0.0, info["scale"])
        mode.boundary_constraints(problem, X0, means, info["scale"])
        return problem, mode.objective.expression(means, problem, mode.n_integrands)
