"""Initial population: uniform random within the bounds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class UniformSampling:
    """Genes drawn uniformly in ``[lower, upper]``."""

    def __call__(self, rng: np.random.Generator, size: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        return lower + (upper - lower) * rng.uniform(size=(size, len(lower)))
