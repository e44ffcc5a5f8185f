"""What the GA optimises: a batch-evaluated, bounded, constrained multi-objective problem (minimisation)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Evaluation:
    """Objectives ``F`` (P x m), constraint violation ``violation`` (P; 0 = feasible, > 0 = infeasible by that
    much) and any extra per-individual columns ``extra`` (name -> array of P) worth recording."""

    F: np.ndarray
    violation: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)


class Problem(Protocol):
    """A problem: bounds on ``n_var`` real genes, ``n_obj`` objectives, batch evaluation."""

    n_var: int
    n_obj: int
    lower: np.ndarray
    upper: np.ndarray
    variable_names: tuple[str, ...]
    objective_names: tuple[str, ...]

    def evaluate(self, X: np.ndarray) -> Evaluation:  # pragma: no cover - protocol
        """Evaluate a batch ``X`` (P x n_var)."""
        ...


class ProblemFactory(Protocol):
    """A picklable recipe that builds its :class:`Problem` inside whichever process evaluates it."""

    def build(self) -> Problem:  # pragma: no cover - protocol
        ...
