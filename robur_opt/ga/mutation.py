"""Polynomial mutation (Deb and Goyal 1996), bounded form of the NSGA-II reference code."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robur_opt.errors import UserInputError


@dataclass(frozen=True)
class PolynomialMutation:
    """Polynomial mutation with distribution index ``eta`` and per-gene probability ``probability``
    (``None``: one over the number of genes that can move)."""

    eta: float = 20.0
    probability: float | None = None

    def __post_init__(self) -> None:
        if self.eta < 0:
            raise UserInputError(f"mutation eta={self.eta} must be >= 0")
        if self.probability is not None and not 0.0 <= self.probability <= 1.0:
            raise UserInputError(f"mutation probability={self.probability} must lie in [0, 1]")

    def __call__(self, rng: np.random.Generator, X: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        X = X.copy()
        width = upper - lower
        movable = width > 0
        probability = self.probability if self.probability is not None else 1.0 / max(1, int(movable.sum()))
        mask = (rng.uniform(size=X.shape) < probability) & movable[None, :]
        u = rng.uniform(size=X.shape)
        safe_width = np.where(movable, width, 1.0)
        delta1 = (X - lower) / safe_width
        delta2 = (upper - X) / safe_width
        power = 1.0 / (self.eta + 1.0)
        low = u < 0.5
        value_low = 2.0 * u + (1.0 - 2.0 * u) * (1.0 - delta1) ** (self.eta + 1.0)
        value_high = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - delta2) ** (self.eta + 1.0)
        delta_q = np.where(low, value_low ** power - 1.0, 1.0 - value_high ** power)
        mutated = np.clip(X + delta_q * width, lower, upper)
        return np.where(mask, mutated, X)
