"""ZDT1, ZDT2, ZDT3 (Zitzler, Deb, Thiele 2000) with their exact Pareto fronts, for validation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.ga.problem import Evaluation

# Hypervolume of each exact front with reference point (1.1, 1.1).
EXACT_HYPERVOLUME = {1: 0.8767, 2: 0.5433, 3: 1.3318}

_ZDT3_REGIONS = ((0.0, 0.0830015349), (0.1822287280, 0.2577623634), (0.4093136748, 0.4538821041),
                 (0.6183967944, 0.6525117038), (0.8233317983, 0.8518328654))


@dataclass(frozen=True)
class ZDT:
    """ZDT problem ``number`` (1, 2 or 3) with ``n_var`` variables in [0, 1]."""

    number: int
    n_var: int = 30

    def __post_init__(self) -> None:
        if self.number not in (1, 2, 3):
            raise UserInputError(f"ZDT number={self.number} must be 1, 2 or 3")
        if self.n_var < 2:
            raise UserInputError(f"n_var={self.n_var} must be >= 2")

    n_obj = 2

    @property
    def lower(self) -> np.ndarray:
        return np.zeros(self.n_var)

    @property
    def upper(self) -> np.ndarray:
        return np.ones(self.n_var)

    @property
    def variable_names(self) -> tuple[str, ...]:
        return tuple(f"x{i + 1}" for i in range(self.n_var))

    objective_names = ("f1", "f2")

    def build(self) -> "ZDT":
        """A ZDT is its own factory."""
        return self

    def evaluate(self, X: np.ndarray) -> Evaluation:
        X = np.atleast_2d(X)
        f1 = X[:, 0]
        g = 1.0 + 9.0 * np.mean(X[:, 1:], axis=1)
        ratio = f1 / g
        if self.number == 1:
            h = 1.0 - np.sqrt(ratio)
        elif self.number == 2:
            h = 1.0 - ratio**2
        else:
            h = 1.0 - np.sqrt(ratio) - ratio * np.sin(10.0 * np.pi * f1)
        return Evaluation(F=np.column_stack([f1, g * h]), violation=np.zeros(len(X)))

    def exact_front(self, points: int = 2000) -> np.ndarray:
        """Points of the exact Pareto front (g = 1)."""
        if self.number == 3:
            f1 = np.concatenate([np.linspace(a, b, points // 5) for a, b in _ZDT3_REGIONS])
            f2 = 1.0 - np.sqrt(f1) - f1 * np.sin(10.0 * np.pi * f1)
        else:
            f1 = np.linspace(0.0, 1.0, points)
            f2 = 1.0 - np.sqrt(f1) if self.number == 1 else 1.0 - f1**2
        return np.column_stack([f1, f2])
