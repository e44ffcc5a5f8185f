"""The decoded values of one solved beat: its collocation polynomials and global variables, self-contained.

What a mode reads to say what a solution means (its coordinates, power, motors): no problem object, no
solver result, only numbers and the transcription that gives the polynomials their shape."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from robur_opt.ocp.collocation import Collocation


@dataclass(frozen=True)
class CollocatedBeat:
    """One beat's decision values: ``start`` (N x nx, each interval's first state), ``points`` (N x d x nx)
    and ``controls`` (N x d x nu) in the mode's layouts, the period, morphology, pitch and the mode's
    design values by name (``design``; ``sinusoid_genes``: all 12 genes when the joints are sinusoidal)."""

    transcription: Collocation
    period_s: float
    morphology: np.ndarray
    pitch_rad: float
    start: np.ndarray
    points: np.ndarray
    controls: np.ndarray
    design: dict[str, np.ndarray] = field(default_factory=dict)
    sinusoid_genes: np.ndarray | None = None

    @functools.cached_property
    def _polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """The states' and their s-derivatives' polynomial coefficients, made once (a re-simulation asks for
        the states at every right-hand side)."""
        return (self.transcription.polynomial(self.start, self.points),
                self.transcription.polynomial(self.start, self.points, derivative=1))

    def states(self, s: np.ndarray) -> np.ndarray:
        """The states (n x nx) at normalised times ``s`` from the collocation polynomials."""
        return self.transcription.evaluate(self._polynomials[0], s)

    def state_rates(self, s: np.ndarray) -> np.ndarray:
        """The states' time derivatives (n x nx) [per second] at normalised times ``s``."""
        return self.transcription.evaluate(self._polynomials[1], s) / self.period_s
