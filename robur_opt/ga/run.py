"""A GA run from start (or from its checkpoint) to its archive, with progress, log lines and records."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.ga.algorithm import EpsilonMOGA
from robur_opt.ga.checkpoint import load_checkpoint, save_checkpoint
from robur_opt.ga.indicators import hypervolume_2d
from robur_opt.ga.termination import MaxGenerations
from robur_opt.io import first_difference


@dataclass(frozen=True)
class RunSettings:
    """Budget and parameters of a run (``generations`` beyond the initial population)."""

    population_size: int = 40
    generations: int = 25
    seed: int = 0
    epsilon: tuple[float, ...] = (0.05, 0.5)
    archive_parent_probability: float = 0.5
    hypervolume_reference: tuple[float, float] = (20.0, 200.0)

    def as_dict(self) -> dict[str, Any]:
        return {"population_size": self.population_size, "generations": self.generations, "seed": self.seed,
                "epsilon": list(self.epsilon), "archive_parent_probability": self.archive_parent_probability,
                "hypervolume_reference": list(self.hypervolume_reference)}


@dataclass
class RunResult:
    """The archive, every evaluated individual, and the run's figures."""

    archive_X: np.ndarray
    archive_F: np.ndarray
    records: dict[str, np.ndarray]
    evaluations: int
    generations: int
    wall_time_s: float
    history: list[dict[str, float]] = field(default_factory=list)


class _Records:
    def __init__(self, arrays: dict[str, np.ndarray] | None = None) -> None:
        self.parts: dict[str, list[np.ndarray]] = {}
        for name, value in (arrays or {}).items():
            if name.startswith("rec_"):
                self.parts[name] = [value]

    def add(self, generation: int, X: np.ndarray, evaluation: Any) -> None:
        items = {"rec_generation": np.full(len(X), generation), "rec_X": X, "rec_F": evaluation.F,
                 "rec_violation": evaluation.violation}
        items.update({f"rec_extra_{k}": np.asarray(v, float) for k, v in evaluation.extra.items()})
        for name, value in items.items():
            self.parts.setdefault(name, []).append(np.asarray(value))

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.concatenate(values) for name, values in self.parts.items()}


def _progress(generation: int, total: int, width: int = 30) -> None:
    if sys.stderr.isatty():
        done = int(width * generation / max(1, total))
        sys.stderr.write(f"\r[{'#' * done}{'.' * (width - done)}] generation {generation}/{total}")
        sys.stderr.flush()
        if generation >= total:
            sys.stderr.write("\n")


def evolve(
    executor: Any,
    lower: np.ndarray,
    upper: np.ndarray,
    settings: RunSettings,
    checkpoint_folder: Path | None = None,
    resume: bool = False,
    run_identity: dict[str, Any] | None = None,
    log: Callable[[str], None] = print,
    stop_after_generation: int | None = None,
) -> RunResult:
    """Run the epsilon-MOGA with ``executor`` until ``settings.generations``.

    ``checkpoint_folder``: checkpoint after every generation there; ``resume``: continue from its checkpoint
    (which must come from a run with the same ``run_identity`` and settings).  ``stop_after_generation``
    ends the call early (as a kill would) without marking the run finished: used to test resumption.
    """
    identity = {"settings": settings.as_dict(), **(run_identity or {})}
    algorithm = EpsilonMOGA(lower, upper, np.asarray(settings.epsilon, float), settings.population_size,
                            settings.seed, archive_parent_probability=settings.archive_parent_probability)
    termination = MaxGenerations(settings.generations)
    records = _Records()
    history: list[dict[str, float]] = []
    elapsed_before = 0.0
    if resume:
        if checkpoint_folder is None:
            raise UserInputError("resume needs the run's output folder (its checkpoint)")
        meta, arrays = load_checkpoint(checkpoint_folder)
        missing = [key for key in ("identity", "algorithm", "history", "wall_time_s") if key not in meta]
        if missing:
            raise UserInputError(f"{checkpoint_folder}/checkpoint.json lacks the key(s) {', '.join(missing)}")
        difference = first_difference(_jsonable(identity), meta["identity"])
        if difference:
            raise UserInputError(f"--resume: the checkpoint in {checkpoint_folder} belongs to a different run: "
                                 f"{difference}")
        try:
            algorithm.restore(meta["algorithm"], arrays)
            records = _Records(arrays)
            history = list(meta["history"])
            elapsed_before = float(meta["wall_time_s"])
        except (KeyError, TypeError, ValueError, IndexError) as error:
            raise UserInputError(f"{checkpoint_folder}/checkpoint.json: the saved state is damaged "
                                 f"({type(error).__name__}: {error})") from None
        log(f"resumed at generation {algorithm.generation} ({algorithm.evaluations} evaluations)")
    start = time.perf_counter()
    while algorithm.generation < 0 or not termination.done(algorithm.generation, algorithm.evaluations):
        X = algorithm.ask()
        evaluation = executor.evaluate(X)
        algorithm.tell(X, evaluation.F, evaluation.violation)
        records.add(algorithm.generation, X, evaluation)
        archive_X, archive_F = algorithm.archive.arrays(algorithm.n_var)
        feasible = int(np.sum(evaluation.violation <= 0))
        line = {
            "generation": algorithm.generation, "evaluations": algorithm.evaluations, "archive_size": len(archive_F),
            "feasible_in_batch": feasible,
            "hypervolume": hypervolume_2d(archive_F, settings.hypervolume_reference) if len(archive_F) else 0.0,
            "best_objective_1": float(archive_F[:, 0].min()) if len(archive_F) else float("nan"),
            "best_objective_2": float(archive_F[:, 1].min()) if len(archive_F) else float("nan"),
        }
        history.append(line)
        log(f"gen {line['generation']:3d}/{settings.generations}  evals {line['evaluations']:6d}  "
            f"feasible {feasible:3d}/{len(X)}  archive {line['archive_size']:3d}  HV {line['hypervolume']:.4g}  "
            f"best f1 {line['best_objective_1']:.4g}  best f2 {line['best_objective_2']:.4g}")
        _progress(algorithm.generation, settings.generations)
        wall = elapsed_before + time.perf_counter() - start
        if checkpoint_folder is not None:
            meta, arrays = algorithm.state()
            arrays.update(records.arrays())
            save_checkpoint(checkpoint_folder, {"generation": algorithm.generation, "identity": identity,
                                                "algorithm": meta, "history": history, "wall_time_s": wall}, arrays)
        if stop_after_generation is not None and algorithm.generation >= stop_after_generation:
            break
    archive_X, archive_F = algorithm.archive.arrays(algorithm.n_var)
    return RunResult(archive_X, archive_F, records.arrays(), algorithm.evaluations, algorithm.generation,
                     elapsed_before + time.perf_counter() - start, history)


def _jsonable(value: Any) -> Any:
    import json

    from robur_opt.io import to_jsonable

    return json.loads(json.dumps(to_jsonable(value)))
