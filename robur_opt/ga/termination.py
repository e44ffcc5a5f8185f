"""When a run stops: after a number of evaluations or of generations."""

from __future__ import annotations

from dataclasses import dataclass

from robur_opt.errors import UserInputError


@dataclass(frozen=True)
class MaxEvaluations:
    """Stop once ``evaluations`` individuals have been evaluated (a generation is never cut)."""

    evaluations: int

    def __post_init__(self) -> None:
        if self.evaluations < 1:
            raise UserInputError(f"evaluations={self.evaluations} must be >= 1")

    def done(self, generation: int, evaluations: int) -> bool:
        return evaluations >= self.evaluations


@dataclass(frozen=True)
class MaxGenerations:
    """Stop after ``generations`` generations beyond the initial population."""

    generations: int

    def __post_init__(self) -> None:
        if self.generations < 0:
            raise UserInputError(f"generations={self.generations} must be >= 0")

    def done(self, generation: int, evaluations: int) -> bool:
        return generation >= self.generations
