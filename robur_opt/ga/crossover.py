"""Simulated binary crossover (Deb and Agrawal 1995), bounded form of the NSGA-II reference code."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robur_opt.errors import UserInputError


@dataclass(frozen=True)
class SBX:
    """SBX with distribution index ``eta`` (larger: children nearer the parents), probability
    ``probability`` per pair and ``variable_probability`` per gene; genes with zero-width bounds stay."""

    eta: float = 20.0
    probability: float = 0.9
    variable_probability: float = 0.5

    def __post_init__(self) -> None:
        if self.eta < 0:
            raise UserInputError(f"SBX eta={self.eta} must be >= 0")
        for name in ("probability", "variable_probability"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise UserInputError(f"SBX {name}={value} must lie in [0, 1]")

    def __call__(self, rng: np.random.Generator, parents_a: np.ndarray, parents_b: np.ndarray,
                 lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Two children per pair of parents (arrays P x n)."""
        a, b = parents_a.copy(), parents_b.copy()
        pairs, n = a.shape
        do_pair = rng.uniform(size=pairs) < self.probability
        do_var = rng.uniform(size=(pairs, n)) < self.variable_probability
        u = rng.uniform(size=(pairs, n))
        swap = rng.uniform(size=(pairs, n)) < 0.5
        mask = do_pair[:, None] & do_var & (np.abs(a - b) > 1e-14) & (upper > lower)[None, :]
        y1, y2 = np.minimum(a, b), np.maximum(a, b)
        spread = np.where(mask, y2 - y1, 1.0)
        exponent = 1.0 / (self.eta + 1.0)

        def beta_q(beta: np.ndarray) -> np.ndarray:
            alpha = 2.0 - beta ** (-(self.eta + 1.0))
            low = u <= 1.0 / alpha
            with np.errstate(invalid="ignore", divide="ignore"):
                return np.where(low, (u * alpha) ** exponent, (1.0 / (2.0 - u * alpha)) ** exponent)

        c1 = 0.5 * (y1 + y2 - beta_q(1.0 + 2.0 * (y1 - lower) / spread) * (y2 - y1))
        c2 = 0.5 * (y1 + y2 + beta_q(1.0 + 2.0 * (upper - y2) / spread) * (y2 - y1))
        c1, c2 = np.clip(c1, lower, upper), np.clip(c2, lower, upper)
        first = np.where(swap, c2, c1)
        second = np.where(swap, c1, c2)
        return np.where(mask, first, a), np.where(mask, second, b)
