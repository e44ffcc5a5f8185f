"""The decoded values of one solved beat: its collocation polynomials and global variables, self-contained.

What a mode reads to say what a solution means (its coordinates, power, motors): no problem object, no
solver result, only numbers and the transcription that gives the polynomials their shape."""

from __future__ import annotations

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

    def states(self, s: np.ndarray) -> np.ndarray:
        """The states (n x nx) at normalised times ``s`` from the collocation polynomials."""
        return self.transcription.interpolate(self.start, self.points, s)

    def state_rates(self, s: np.ndarray) -> np.ndarray:
        """The states' time derivatives (n x nx) [per second] at normalised times ``s``."""
        return self.transcription.interpolate(self.start, self.points, s, derivative=1) / self.period_s
