"""A whole study: its runs scheduled as tasks (in this process, on a local process pool, or on a Dask
cluster), a progress line with the time left after each, then the tables and figures.

Each run is one task doing its stages in order in ``OUT/runs/<speed>_run<k>_<folding>/`` (see
:mod:`robur_opt.study.task`), so a study killed at any point resumes where it stopped and, its runs being
deterministic, writes the same ``study.csv``.  On a Dask cluster ``OUT`` must be a folder every worker
sees (a shared file system).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from robur_opt.errors import UserInputError
from robur_opt.io import FileSet
from robur_opt.study.figures import power_figure, wingbeat_figure
from robur_opt.study.settings import StudySettings, StudyTask
from robur_opt.study.table import (
    SAVINGS_COLUMNS,
    SPREAD_COLUMNS,
    STUDY_COLUMNS,
    folding_savings,
    sort_rows,
    spread_table,
    study_row,
)
from robur_opt.study.task import run_task
from robur_opt.runtime import check_settings, start_worker

EXECUTORS = ("process", "inprocess", "dask")


def _guarded_task(task: StudyTask, settings: StudySettings, folder: str, threads: int) -> tuple[str, Any]:
    """Run a task in a worker: ``("ok", answers)``, ``("input", message)`` for a user error, ``("error",
    message)`` for anything else (its traceback written to ``folder/error.txt``)."""
    try:
        return "ok", run_task(task, settings, folder, threads)
    except UserInputError as error:
        return "input", str(error)
    except Exception as error:   # a bug must not take the other runs with it; it is reported, not hidden
        Path(folder).mkdir(parents=True, exist_ok=True)
        (Path(folder) / "error.txt").write_text(traceback.format_exc(), encoding="utf-8")
        return "error", f"{type(error).__name__}: {error} (traceback in {folder}/error.txt)"


def _summary(task: StudyTask, answers: list[dict[str, Any]]) -> str:
    parts = [f"{a['stage']} {a['specific_power_W_per_kg']:.2f}" if a["found"] else f"{a['stage']} none" for a in answers]
    return f"{task.name}: " + ", ".join(parts) + " W/kg"


def run_study(settings: StudySettings, out: str | Path, executor: str = "process", workers: int | None = None,
              dask_address: str | None = None, progress: Callable[[str], None] = print) -> dict[str, Any]:
    """Run (or resume) every run of the study, then write ``study.csv``, ``spread.csv``,
    ``folding_savings.csv`` (both folding settings), ``study.json`` and the figures into ``out``.

    Returns
    -------
    dict: ``rows`` (the study.csv rows as dicts), ``spread``, ``folding_savings``, ``errors`` (task name ->
    message of runs that raised), ``paths`` (the files written), ``wall_time_s`` and ``stage_wall_time_s``
    (compute time per stage summed over the runs, as recorded when each stage was computed).
    """
    check_settings()
    if executor not in EXECUTORS:
        raise UserInputError(f"executor={executor!r} must be one of {', '.join(EXECUTORS)}")
    out = Path(out)
    tasks = settings.tasks()
    cores = os.cpu_count() or 1
    started = time.perf_counter()
    results: dict[StudyTask, tuple[str, Any]] = {}

    def finished(task: StudyTask, outcome: tuple[str, Any]) -> None:
        results[task] = outcome
        done, elapsed = len(results), time.perf_counter() - started
        left = elapsed / done * (len(tasks) - done)
        text = _summary(task, outcome[1]) if outcome[0] == "ok" else f"{task.name}: FAILED: {outcome[1]}"
        progress(f"[{done}/{len(tasks)}] {text}; {elapsed / 60:.1f} min elapsed, about {left / 60:.1f} min left")

    folder = lambda task: str(out / "runs" / task.name)  # noqa: E731
    if executor == "inprocess":
        for task in tasks:
            finished(task, _guarded_task(task, settings, folder(task), cores))
    elif executor == "process":
        context = multiprocessing.get_context("spawn")   # CasADi and threads: never fork a live process
        pool = concurrent.futures.ProcessPoolExecutor(workers or cores, mp_context=context, initializer=start_worker,
                                                      initargs=(os.getpid(),))
        try:
            futures = {pool.submit(_guarded_task, task, settings, folder(task), 1): task for task in tasks}
            for future in concurrent.futures.as_completed(futures):
                finished(futures[future], future.result())
        except BaseException:   # Ctrl-C or SIGTERM: the runs stop at once (their finished stages stay on disk)
            _end_workers(pool)
            raise
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
    else:
        from dask.distributed import Client, LocalCluster, as_completed

        client = Client(dask_address) if dask_address else Client(LocalCluster(n_workers=workers or cores,
                                                                                threads_per_worker=1))
        try:
            futures = {client.submit(_guarded_task, task, settings, folder(task), 1, pure=False): task for task in tasks}
            for future in as_completed(list(futures)):
                finished(futures[future], future.result())
        finally:
            client.close()
    user_errors = [message for kind, message in results.values() if kind == "input"]
    if user_errors:
        raise UserInputError(user_errors[0])
    rows = sort_rows([study_row(task, answer) for task, (kind, answers) in results.items() if kind == "ok"
                      for answer in answers])
    errors = {task.name: message for task, (kind, message) in results.items() if kind == "error"}
    spread, savings = spread_table(rows), folding_savings(rows) if len(settings.folding_settings) == 2 else None
    wall, stage_times = time.perf_counter() - started, _stage_times(results)
    paths = write_study(out, rows, spread, savings, {"settings": settings.as_dict(), "errors": errors,
                                                     "wall_time_s": wall, "executor": executor,
                                                     "stage_wall_time_s": stage_times})
    return {"rows": rows, "spread": spread, "folding_savings": savings, "errors": errors, "paths": paths,
            "wall_time_s": wall, "stage_wall_time_s": stage_times}


def _end_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Terminate ``pool``'s workers and wait for them (a second at most each): an interrupted study must not
    go on computing, nor keep this process waiting at exit for the stages in flight (each stage is written
    as a set, so a stage cut short leaves nothing behind and a resume computes it again)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=1.0)
        if process.is_alive():
            process.kill()
            process.join(timeout=1.0)


def _stage_times(results: dict[StudyTask, tuple[str, Any]]) -> dict[str, float]:
    """Total compute time per stage over the runs (as recorded when each stage was computed)."""
    totals: dict[str, float] = {}
    for kind, answers in results.values():
        for answer in answers if kind == "ok" else ():
            totals[answer["stage"]] = totals.get(answer["stage"], 0.0) + float(answer.get("wall_time_s", 0.0))
    return totals


def write_study(folder: Path, rows: list[dict[str, Any]], spread: list[dict[str, Any]],
                savings: list[dict[str, Any]] | None, metadata: dict[str, Any]) -> list[Path]:
    """The tables, ``study.json`` and the figures, replacing the old ones together."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = lambda columns, items: [[item[c] for c in columns] for item in items]  # noqa: E731
    with FileSet() as files:
        paths = [files.write_csv(folder / "study.csv", STUDY_COLUMNS, table(STUDY_COLUMNS, rows)),
                 files.write_csv(folder / "spread.csv", SPREAD_COLUMNS, table(SPREAD_COLUMNS, spread))]
        if savings is not None:
            paths.append(files.write_csv(folder / "folding_savings.csv", SAVINGS_COLUMNS, table(SAVINGS_COLUMNS, savings)))
        paths.append(files.write_json(folder / "study.json", {**metadata, "rows": rows, "spread": spread,
                                                              "folding_savings": savings}))
        for name, make in (("study_power.png", power_figure), ("study_wingbeat.png", wingbeat_figure)) if rows else ():
            figure = make(rows)
            try:
                paths.append(files.save_figure(folder / name, figure, dpi=100, bbox_inches="tight"))
            finally:
                plt.close(figure)
    return paths
