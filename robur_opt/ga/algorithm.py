"""The epsilon-MOGA: a generational NSGA-II loop whose result is an epsilon-dominance archive.

Each generation (``ask``): parents by binary tournament on (constrained rank, crowding) from the population,
and, with probability ``archive_parent_probability`` per pair, the second parent drawn uniformly from the
archive (the epsilon-MOEA's use of its archive, Deb, Mohan and Mishra 2005); SBX children, polynomial
mutation.  ``tell``: the children are evaluated elsewhere; NSGA-II survival on parents + children keeps the
population size; every feasible child is offered to the archive in order.  Parts are passed in as objects;
the state is plain arrays plus the generator state, so a run can be checkpointed and resumed exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.ga.archive import EpsilonArchive
from robur_opt.ga.crossover import SBX
from robur_opt.ga.mutation import PolynomialMutation
from robur_opt.ga.ranking import binary_tournament, rank_and_crowding, survival
from robur_opt.ga.sampling import UniformSampling


@dataclass
class EpsilonMOGA:
    """Ask/tell engine over bounds ``lower``, ``upper`` for ``n_obj`` objectives."""

    lower: np.ndarray
    upper: np.ndarray
    epsilon: np.ndarray
    population_size: int = 100
    seed: int = 0
    sampling: Any = field(default_factory=UniformSampling)
    crossover: Any = field(default_factory=SBX)
    mutation: Any = field(default_factory=PolynomialMutation)
    archive_parent_probability: float = 0.5
    archive_origin: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.lower = np.asarray(self.lower, dtype=float)
        self.upper = np.asarray(self.upper, dtype=float)
        if self.lower.shape != self.upper.shape or np.any(self.lower > self.upper):
            raise UserInputError("lower and upper bounds must have one entry per gene with lower <= upper")
        if self.population_size < 4 or self.population_size % 2:
            raise UserInputError(f"population_size={self.population_size} must be even and >= 4")
        if not 0.0 <= self.archive_parent_probability <= 1.0:
            raise UserInputError(f"archive_parent_probability={self.archive_parent_probability} must lie in [0, 1]")
        self.rng = np.random.default_rng(self.seed)
        self.archive = EpsilonArchive(np.asarray(self.epsilon, float), self.archive_origin)
        self.X = np.zeros((0, self.lower.size))
        self.F = np.zeros((0, self.archive.epsilon.size))
        self.violation = np.zeros(0)
        self.generation = -1      # -1: the initial population has not been told yet
        self.evaluations = 0

    @property
    def n_var(self) -> int:
        return self.lower.size

    def ask(self) -> np.ndarray:
        """The next batch to evaluate: the initial sample, then one generation of children."""
        if self.generation < 0:
            return self.sampling(self.rng, self.population_size, self.lower, self.upper)
        ranks, crowding = rank_and_crowding(self.F, self.violation)
        pairs = self.population_size // 2
        first = self.X[binary_tournament(self.rng, ranks, crowding, pairs)]
        second = self.X[binary_tournament(self.rng, ranks, crowding, pairs)]
        if len(self.archive):
            archive_X, _ = self.archive.arrays(self.n_var)
            from_archive = self.rng.uniform(size=pairs) < self.archive_parent_probability
            picks = archive_X[self.rng.integers(0, len(archive_X), pairs)]
            second = np.where(from_archive[:, None], picks, second)
        child_a, child_b = self.crossover(self.rng, first, second, self.lower, self.upper)
        children = np.concatenate([child_a, child_b])
        return self.mutation(self.rng, children, self.lower, self.upper)

    def tell(self, X: np.ndarray, F: np.ndarray, violation: np.ndarray) -> None:
        """Take the evaluated batch from :meth:`ask`."""
        X, F, violation = np.asarray(X, float), np.asarray(F, float), np.asarray(violation, float)
        bad = (violation <= 0) & ~np.all(np.isfinite(F), axis=1)
        if bad.any():
            raise ValueError("a feasible individual must have finite objectives; mark failures as infeasible")
        F = np.where(np.isfinite(F), F, np.inf)
        for x, f, v in zip(X, F, violation):
            if v <= 0:
                self.archive.add(x, f)
        if self.generation < 0:
            self.X, self.F, self.violation = X, F, violation
        else:
            all_X = np.concatenate([self.X, X])
            all_F = np.concatenate([self.F, F])
            all_v = np.concatenate([self.violation, violation])
            keep = survival(np.where(np.isfinite(all_F), all_F, 1e300), all_v, self.population_size)
            self.X, self.F, self.violation = all_X[keep], all_F[keep], all_v[keep]
        self.generation += 1
        self.evaluations += len(X)

    # -- checkpointing ---------------------------------------------------------------------------
    def state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """Plain-data state: JSON-able metadata (with the generator state) and arrays."""
        archive_X, archive_F = self.archive.arrays(self.n_var)
        meta = {"generation": self.generation, "evaluations": self.evaluations,
                "rng_state": self.rng.bit_generator.state}
        arrays = {"X": self.X, "F": self.F, "violation": self.violation,
                  "archive_X": archive_X, "archive_F": archive_F}
        return meta, arrays

    def restore(self, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Continue from a :meth:`state`; archive members re-enter in their stored order."""
        self.generation = int(meta["generation"])
        self.evaluations = int(meta["evaluations"])
        self.rng.bit_generator.state = meta["rng_state"]
        self.X, self.F, self.violation = (np.asarray(arrays[k], float) for k in ("X", "F", "violation"))
        self.archive = EpsilonArchive(self.archive.epsilon, self.archive.origin)
        self.archive.X = [np.array(x) for x in arrays["archive_X"]]
        self.archive.F = [np.array(f) for f in arrays["archive_F"]]
