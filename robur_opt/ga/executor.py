"""Where a batch is evaluated: in this process, in a pool of processes, or on a Dask cluster.

Executors take a picklable problem *factory* (``factory.build() -> Problem``); each worker process builds its
problem once (CasADi functions compiled or loaded there) and keeps it, so no solver or compiled function is
ever pickled across processes.  A batch is split into contiguous chunks, one per worker, and the results are
put back in order, so every executor returns the same numbers.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
from typing import Any

import numpy as np

from robur_opt.errors import UserInputError
from robur_opt.ga.problem import Evaluation, Problem, ProblemFactory
from robur_opt.runtime import start_worker

_WORKER_PROBLEMS: dict[int, Problem] = {}


def _worker_problem(factory: ProblemFactory) -> Problem:
    key = hash(repr(factory))
    if key not in _WORKER_PROBLEMS:
        _WORKER_PROBLEMS[key] = factory.build()
    return _WORKER_PROBLEMS[key]


def _evaluate_chunk(factory: ProblemFactory, X: np.ndarray) -> Evaluation:
    return _worker_problem(factory).evaluate(X)


def _merge(parts: list[Evaluation]) -> Evaluation:
    extra_names = parts[0].extra.keys() if parts else ()
    return Evaluation(
        F=np.concatenate([p.F for p in parts]),
        violation=np.concatenate([p.violation for p in parts]),
        extra={name: np.concatenate([np.asarray(p.extra[name]) for p in parts]) for name in extra_names},
    )


def _chunks(X: np.ndarray, count: int) -> list[np.ndarray]:
    return [c for c in np.array_split(X, max(1, min(count, len(X)))) if len(c)]


class InProcessExecutor:
    """Evaluate in this process (the vectorised flight model maps the batch over threads itself)."""

    def __init__(self, factory: ProblemFactory) -> None:
        self.set_factory(factory)

    def set_factory(self, factory: ProblemFactory) -> None:
        """Evaluate another problem from now on."""
        self.factory = factory
        self.problem = _worker_problem(factory)

    def evaluate(self, X: np.ndarray) -> Evaluation:
        return self.problem.evaluate(X)

    def close(self) -> None:
        pass


class ProcessPoolExecutor:
    """Evaluate in ``workers`` processes (default: the cores), one chunk of the batch each."""

    def __init__(self, factory: ProblemFactory, workers: int | None = None) -> None:
        self.factory = factory
        self.workers = workers or os.cpu_count() or 1
        context = multiprocessing.get_context("spawn")  # CasADi and threads: never fork a live process
        self.pool = concurrent.futures.ProcessPoolExecutor(self.workers, mp_context=context,
                                                           initializer=start_worker, initargs=(os.getpid(),))

    def set_factory(self, factory: ProblemFactory) -> None:
        """Evaluate another problem from now on (each worker builds it once, on first use)."""
        self.factory = factory

    def evaluate(self, X: np.ndarray) -> Evaluation:
        futures = [self.pool.submit(_evaluate_chunk, self.factory, chunk) for chunk in _chunks(X, self.workers)]
        return _merge([f.result() for f in futures])

    def close(self) -> None:
        self.pool.shutdown()


class DaskExecutor:
    """Evaluate on a Dask distributed cluster through ``client`` (a ``dask.distributed.Client``)."""

    def __init__(self, factory: ProblemFactory, client: Any, chunks: int | None = None) -> None:
        self.factory = factory
        self.client = client
        self.chunks = chunks or max(1, len(client.scheduler_info().get("workers", {})))

    def set_factory(self, factory: ProblemFactory) -> None:
        """Evaluate another problem from now on."""
        self.factory = factory

    def evaluate(self, X: np.ndarray) -> Evaluation:
        futures = [self.client.submit(_evaluate_chunk, self.factory, chunk, pure=False)
                   for chunk in _chunks(X, self.chunks)]
        return _merge(self.client.gather(futures))

    def close(self) -> None:
        pass


EXECUTORS = ("inprocess", "process", "dask")
"""The executors :func:`make_executor` makes."""


def make_executor(kind: str, factory: ProblemFactory, workers: int | None = None, dask_address: str | None = None):
    """``"inprocess"``, ``"process"`` or ``"dask"`` (a local cluster unless ``dask_address`` is given)."""
    if kind == "inprocess":
        return InProcessExecutor(factory)
    if kind == "process":
        return ProcessPoolExecutor(factory, workers)
    if kind == "dask":
        from dask.distributed import Client, LocalCluster

        client = Client(dask_address) if dask_address else Client(LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                                                                threads_per_worker=1))
        executor = DaskExecutor(factory, client)
        executor.close = client.close  # type: ignore[method-assign]
        return executor
    raise UserInputError(f"executor={kind!r} must be 'inprocess', 'process' or 'dask'")
